"""Offline goal recognition over a recorded bag: ``evaluate bag <path>`` (no ROS graph).

    evaluate bag BAG [--model PT] [--measure maxutil|advantage|likelihood] [--temperature T]
                     [--forgetting F] [--sigma S] [--critic-head min|q1] [--score-floor F]
                     [--hold-below H] [--observability P] [--mode sampling|failure]
                     [--noise none|gaussian|...] [--snr-db DB] [--seed N] [--out DIR] [--plot] [--json]

Runs the same recogniser core (:mod:`gr_drl_ros.core.recognizer`) and filters
(:mod:`gr_drl_ros.core.filters`) that ``recognizer_node`` runs, batched over the whole bag:

1. Decode ``odom``, ``scan`` and ``cmd_vel`` straight from their CDR bytes
   (:func:`gr_drl_ros.evaluation.bag_data.read_bag_data`).
2. Feed them, with the ``candidate_goals`` messages, in the recorder's receive order through
   the node's own bookkeeping (:class:`gr_drl_ros.core.bookkeeping.Bookkeeper`, see
   :func:`run_bookkeeping`): pairing by stamp, the time rules, goal ids, restarts, validation,
   then the online observation filter. The node's start goals (``--world``) are in force until
   the first ``candidate_goals`` message.
3. Score every observation against every goal in one batched pass
   (:func:`gr_drl_ros.core.recognizer.score_batch`) and turn running scores into posteriors
   (:func:`gr_drl_ros.core.recognizer.posteriors_from_scores`).

Prints the final answer against the bag's true goal (``true_goal`` / ``true_goal/name``) and,
when the bag holds the live node's ``goal_estimate``, how far the offline posteriors are from
the recorded ones. Writes ``posteriors.csv`` (and ``posteriors.png`` with ``--plot``) to
``--out``. No rclpy: this module and everything it imports run without ROS.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.bags import io as bag_io
from gr_drl_ros.core.bookkeeping import NS_PER_S
from gr_drl_ros.core.rows import rows_of, take
from gr_drl_ros.evaluation.bag_feed import feed, no_gc_pauses, run_bookkeeping  # noqa: F401
# reading the bag is bag_data's; its names are imported from here by the tests and the sweep
from gr_drl_ros.evaluation.bag_data import (KIND_CMD, KIND_GOALS, KIND_ODOM, KIND_SCAN, REQUIRED,  # noqa: F401
                                            BagData, Estimates, decode_estimates, read_bag_data)
from gr_drl_ros.nodes.topics import CANDIDATE_GOALS, CMD_VEL, ODOM, SCAN  # noqa: F401


# --------------------------------------------------------------------------------------------
# Recognition over the bag


@dataclass
class BagEvaluation:
    """Offline posteriors of a bag, one row per observation offered to the recogniser.

    Attributes:
        t: (T,) observation times (s).
        segment: (T,) run id (a new run after a time jump back or a new goal set).
        delivered: (T,) whether the filters delivered it (an update of the posterior).
        goal_ids: per row, the ids of the goals its posterior is over.
        posteriors: per row, the posterior (G,) after that observation.
        true_goal_id: the true goal matched to the final goal set (None if unknown).
        final_id: the final answer (argmax of the last posterior).
        recorded_max_abs_diff: max |offline - recorded| over the recorded goal_estimate
            messages matched by time (None when the bag has none).
        n_matched: how many recorded estimates were compared.
        scores: per row, the running scores (G,) the posterior is the softmax of (over the
            temperature); :mod:`gr_drl_ros.evaluation.calibrate` refits the temperature on them.
    """

    t: np.ndarray
    segment: np.ndarray
    delivered: np.ndarray
    goal_ids: list
    posteriors: list
    true_goal_id: Optional[str]
    final_id: Optional[str]
    recorded_max_abs_diff: Optional[float] = None
    n_matched: int = 0
    problems: list = field(default_factory=list)
    scores: list = field(default_factory=list)
    stamps: Optional[np.ndarray] = None  #: (T,) observation stamps, integer ns
    #: (T, G) every posterior, when one goal set holds throughout (``posteriors`` are its rows)
    posterior_matrix: Optional[np.ndarray] = None

    @property
    def correct(self) -> Optional[bool]:
        return None if self.true_goal_id is None or self.final_id is None else self.final_id == self.true_goal_id


_SKIP_WHAT = {"order": "out-of-order observations skipped", "invalid": "observations failed validation",
              "nogoals": "observations before any goal set skipped", "cmd": "non-finite commands skipped",
              "duplicate": "second observations for one stamp skipped", "goals": "goal sets refused",
              "noscan": "commands without a scan at or before their time skipped",
              "waiting": "commands before any odometry skipped",
              "field": "messages with a non-finite field skipped"}


def evaluate_data(data: BagData, policy, rcfg, fcfg=None, world_goals: Optional[np.ndarray] = None,
                  world_ids: Optional[Sequence[str]] = None, bulk: bool = True,
                  precision: str = "float32") -> BagEvaluation:
    """Run the recogniser core over decoded bag data exactly as ``recognizer_node`` would have.

    The bookkeeping is the node's own (:func:`run_bookkeeping`: pairing, time rules, goal
    sets, validation, the online filter, message by message in receive order); the scoring is
    one batched pass per goal set and the posteriors a cumulative sum per run.

    Args:
        data: from :func:`read_bag_data`.
        policy: :func:`gr_drl_ros.core.td3.load_policy` result.
        rcfg: :class:`gr_drl_ros.core.recognizer.RecognizerConfig`.
        fcfg: :class:`gr_drl_ros.core.filters.FilterConfig` (None: everything delivered, no noise).
        world_goals, world_ids: the goals the node starts with (its ``goals``/``goal_ids``
            parameters; ids of topic goals are matched to them). Used until the bag's first
            ``candidate_goals`` message.
        bulk: False: every message through the Bookkeeper one by one, even where the bulk
            path gives the same (:func:`gr_drl_ros.evaluation.bag_feed.feed`).
        precision: ``float32`` (what the node computes) or ``bfloat16``
            (:func:`gr_drl_ros.core.measures.score_states`: faster, slightly different).
    Raises:
        ValueError: no goal set at all, or no observation.
    """
    with no_gc_pauses():
        return _evaluate(data, policy, rcfg, fcfg, world_goals, world_ids, bulk, precision)


def _evaluate(data: BagData, policy, rcfg, fcfg, world_goals, world_ids, bulk=True,
              precision="float32") -> BagEvaluation:
    from gr_drl_ros.core import recognizer
    from gr_drl_ros.core.measures import check_precision

    check_precision(precision)
    fed, sets = feed(data, policy.spec, rcfg, fcfg, world_goals, world_ids, bulk)
    problems = list(data.problems)
    for kind, (n, example) in fed.skipped.items():
        problems.append(f"{n} {_SKIP_WHAT.get(kind, kind)} (first: {example})")
    T = len(fed.stamps)
    if T == 0:
        raise ValueError(f"bag '{data.path}': no observation could be made (each needs a {CMD_VEL} "
                         f"after an {ODOM} and a {SCAN}, and a goal set)")
    t_arr = fed.stamps / NS_PER_S
    run_arr, set_arr, del_arr = fed.runs, fed.sets, fed.delivered
    poses, prevs, cmds, ranges = fed.poses, fed.prevs, fed.cmds, fed.ranges
    posts: list = [None] * T
    running_rows: list = [None] * T
    ids_rows: list = [None] * T
    one_set = len(np.unique(set_arr)) == 1
    matrix = None  # one goal set: every posterior a row of one (T, G) array, for compare_recorded
    for e in np.unique(set_arr):
        rows = np.flatnonzero(set_arr == e)
        goals, ids = sets[int(e)]
        # one goal set over the whole bag (the usual case): the arrays as they are, not a copy;
        # the laser rows are never copied whole (core/rows.py)
        pick = (lambda x: x) if len(rows) == T else (lambda x: take(x, rows))
        step = recognizer.score_batch_with(policy, rows_of(ranges, rows), pick(poses), pick(prevs), pick(cmds),
                                           goals, rcfg, precision)
        for run_id in np.unique(run_arr[rows]):
            sel = run_arr[rows] == run_id
            run_rows = rows[sel]
            # views where the run's rows are consecutive (the usual bag)
            at = lambda x: take(x, run_rows)  # noqa: E731
            running, post, _ = recognizer.checked_posteriors(policy, take(step, np.flatnonzero(sel)),
                                                             rows_of(ranges, run_rows), at(poses), at(prevs),
                                                             at(cmds), goals, rcfg, at(del_arr), precision)
            if one_set:
                matrix = np.empty((T, post.shape[1])) if matrix is None else matrix
                matrix[run_rows] = post
                post = matrix[run_rows] if len(run_rows) < T else matrix
            a, b = int(run_rows[0]), int(run_rows[-1]) + 1
            if b - a == len(run_rows):  # contiguous rows (the usual case): slice assignment
                posts[a:b], running_rows[a:b], ids_rows[a:b] = list(post), list(running), [ids] * (b - a)
                continue
            for j, row in enumerate(run_rows.tolist()):
                posts[row], running_rows[row], ids_rows[row] = post[j], running[j], ids
    final_ids = ids_rows[-1]
    final_id = final_ids[int(np.argmax(posts[-1]))]
    true_id = match_true_goal(data, sets[int(set_arr[-1])][0], final_ids)
    ev = BagEvaluation(t_arr, run_arr, del_arr, ids_rows, posts, true_id, final_id, problems=problems,
                       scores=running_rows, stamps=fed.stamps, posterior_matrix=matrix)
    compare_recorded(ev, data)
    return ev


def match_true_goal(data: BagData, goals: np.ndarray, ids: list, tol: float = 0.05) -> Optional[str]:
    """The id of the true goal among ``goals``: the goal within ``tol`` metres of the
    ``true_goal`` position, else its name (``true_goal/name``) if that is one of ``ids``."""
    if data.true_goal is not None:
        d = np.hypot(goals[:, 0] - data.true_goal[0], goals[:, 1] - data.true_goal[1])
        if d.min() <= tol:
            return ids[int(np.argmin(d))]
    if data.true_goal_name in ids:
        return data.true_goal_name
    return None


def compare_recorded(ev: BagEvaluation, data: BagData, time_tol: float = 1e-6) -> None:
    """Fill ``recorded_max_abs_diff``: each recorded estimate against the offline posterior of
    the delivered observation with the same time and goal ids (rows are searched in order,
    so a looping bag matches each pass)."""
    if not len(data.estimates) or not len(ev.t):
        return
    rows = np.flatnonzero(ev.delivered)
    got = _match_in_one_pass(ev, data.estimates, rows, time_tol)
    if got is None:
        got = _match_in_order(ev, data.estimates, rows, time_tol)
    worst, n = got
    ev.recorded_max_abs_diff, ev.n_matched = (worst if n else None), n


def _match_in_order(ev: BagEvaluation, estimates, rows: np.ndarray, time_tol: float) -> tuple[float, int]:
    """Each estimate to the first delivered row at or after the last match within
    ``time_tol`` of its time; (worst difference, number compared)."""
    worst, n, j = 0.0, 0, 0
    for est in estimates:
        k = j
        while k < len(rows) and abs(ev.t[rows[k]] - est["t"]) > time_tol:
            k += 1
        if k == len(rows):
            continue
        row = rows[k]
        j = k + 1
        p = ev.posteriors[row]
        if list(est["ids"]) != list(ev.goal_ids[row]) or len(p) != len(est["p"]):
            continue
        worst = max(worst, float(np.max(np.abs(est["p"] - p))))
        n += 1
    return worst, n


def _match_in_one_pass(ev: BagEvaluation, estimates, rows: np.ndarray, time_tol: float):
    """:func:`_match_in_order` on whole arrays for the usual bag, one pass: delivered rows'
    times strictly increasing and estimates more than ``2 * time_tol`` apart, so that the
    first row within the tolerance is found by a sorted search and never lies before the last
    match. None for any other bag."""
    if not isinstance(estimates, Estimates):
        return None
    t_rows, t_est = ev.t[rows], estimates.t
    if np.any(np.diff(t_rows) <= 0) or np.any(np.diff(t_est) <= 2 * time_tol):
        return None
    k = np.searchsorted(t_rows, t_est - time_tol, side="left")
    hit = k < len(rows)
    hit[hit] = np.abs(t_rows[k[hit]] - t_est[hit]) <= time_tol
    est_i, row_i = np.flatnonzero(hit), rows[k[hit]]
    worst, n = 0.0, 0
    # by (estimate layout, row's goal id list): the ids compared once per pair
    matrix = ev.posterior_matrix
    id_key = np.zeros(len(row_i), np.int64) if matrix is not None else \
        np.array([id(ev.goal_ids[r]) for r in row_i.tolist()], np.int64)
    lay = estimates.layout[est_i]
    single = lay < 0
    for e, r in zip(est_i[single].tolist(), row_i[single].tolist()):  # decoded alone: one by one
        w, c = _match_in_order(ev, [estimates[e]], np.array([r]), np.inf)
        worst, n = (max(worst, w), n + 1) if c else (worst, n)
    pairs = np.stack([lay[~single], id_key[~single]], axis=1) if (~single).any() else np.zeros((0, 2), np.int64)
    for la, key in {tuple(x) for x in pairs.tolist()}:
        sel = np.flatnonzero(~single & (lay == la) & (id_key == key))
        e0, r0 = int(est_i[sel[0]]), int(row_i[sel[0]])
        p0 = ev.posteriors[r0]
        if list(estimates.ids[e0]) != list(ev.goal_ids[r0]) or len(p0) != len(estimates.p[e0]):
            continue
        post = matrix[row_i[sel]] if matrix is not None else np.stack([ev.posteriors[r] for r in row_i[sel].tolist()])
        rec = np.stack([estimates.p[e] for e in est_i[sel].tolist()])
        per = np.max(np.abs(rec - post), axis=1)
        per = per[~np.isnan(per)]  # as max(worst, nan) keeps worst, one by one
        worst = max(worst, float(per.max())) if len(per) else worst
        n += len(sel)
    return worst, n


# --------------------------------------------------------------------------------------------
# Output


def write_csv(ev: BagEvaluation, path: Path) -> None:
    """``t, segment, delivered, best, p_<id>...`` one row per observation."""
    width = max(len(i) for i in ev.goal_ids)
    ids0 = max(ev.goal_ids, key=len)
    with open(path, "w", encoding="utf8") as f:
        f.write(",".join(["t", "segment", "delivered", "best", *[f"p_{g}" for g in ids0]]) + "\n")
        for k in range(len(ev.t)):
            p, ids = ev.posteriors[k], ev.goal_ids[k]
            cells = [f"{ev.t[k]:.9f}", str(int(ev.segment[k])), str(int(ev.delivered[k])), ids[int(np.argmax(p))]]
            cells += [f"{x:.9g}" for x in p] + [""] * (width - len(p))
            f.write(",".join(cells) + "\n")


def write_plot(ev: BagEvaluation, path: Path, title: str) -> None:
    """Posterior of each goal over time (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    ids = max(ev.goal_ids, key=len)
    posteriors = np.full((len(ev.t), len(ids)), np.nan)
    for k, p in enumerate(ev.posteriors):
        posteriors[k, :len(p)] = p
    t = ev.t - ev.t[0]
    for g in range(len(ids)):
        lw = 2.5 if ids[g] == ev.true_goal_id else 1.2
        ax.plot(t, posteriors[:, g], lw=lw, label=ids[g] + (" (true)" if ids[g] == ev.true_goal_id else ""))
    ax.set_xlabel("time since first observation (s)")
    ax.set_ylabel("P(goal | observations)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.legend(loc="center left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def node_goals(world: Optional[str], data: BagData) -> tuple[Optional[np.ndarray], Optional[list]]:
    """The goal set ``recognizer_node`` starts with, as far as the bag tells.

    The node's default is every goal of the test map (``goals``/``goal_ids`` parameters); a
    demo run passes a subset by id. With a recorded ``goal_estimate`` the ids it names are
    taken (in its order) from the world (``world``, default ``test_map_dynamic``, as the node); otherwise all of
    the world's goals. Goals from ``candidate_goals`` messages in the bag take over from them
    as they arrive, with ids matched to these.
    """
    from sim_bridge.world_config import DEFAULT_WORLD, load_world

    w = load_world(world or DEFAULT_WORLD)
    by_id = {g.name: (g.x, g.y) for g in w.goals}
    if data.estimates and all(i in by_id for i in data.estimates[0]["ids"]):
        ids = list(data.estimates[0]["ids"])
    else:
        ids = [g.name for g in w.goals]
    return np.array([by_id[i] for i in ids], dtype=np.float64), ids


def build_parser() -> tuple:
    """The parser and its recogniser flags (made from recognizer_node's parameter table, so they
    have the node's defaults and accept what the node accepts; check them with ``flags.check``)."""
    from gr_drl_ros.core.measures import PRECISIONS
    from gr_drl_ros.nodes.params import Flags
    from gr_drl_ros.nodes.recognizer_params import SPEC

    ap = argparse.ArgumentParser(prog="evaluate bag", description="Offline goal recognition over a bag.")
    ap.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    ap.add_argument("--model", default=None, help="TD3 checkpoint (default: the shipped model)")
    flags = Flags(ap)
    for name in RECOGNIZER_FLAGS:
        flags.add(SPEC[name])
    flags.add(SPEC["reorder_tolerance_s"], "--reorder-tolerance")
    for name, flag in FILTER_FLAGS.items():
        flags.add(SPEC[name], flag)
    ap.add_argument("--namespace", default="", help="robot namespace of the topics (/robot1)")
    ap.add_argument("--world", default=None,
                    help="world whose goals the recogniser started with (default: test_map_dynamic, as the node)")
    ap.add_argument("--out", default=None, help="directory for posteriors.csv (and .png with --plot)")
    ap.add_argument("--plot", action="store_true", help="also write posteriors.png")
    ap.add_argument("--json", action="store_true", help="print one JSON line with the result")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads for the networks (default 1, as recognizer_node: on a shared "
                         "machine a second thread waits on the other processes, docs/bags.md)")
    ap.add_argument("--precision", choices=PRECISIONS, default="float32",
                    help="number format of the networks' hidden layers: float32 (default, what "
                         "recognizer_node computes) or bfloat16 (about 3x faster on a CPU with AMX or "
                         "AVX512-BF16, posteriors slightly different; docs/bags.md)")
    return ap, flags


#: recognizer_node parameters that ``evaluate bag`` takes as flags of the same name
RECOGNIZER_FLAGS = ("measure", "temperature", "forgetting", "sigma", "critic_head", "scan_denoise",
                    "scan_median_window", "scan_noise_threshold", "score_floor", "hold_below", "own_actor_prior",
                    "own_actor_sigma", "distance_weight", "advantage_weight")
#: recognizer_node's filter parameters and their flags here
FILTER_FLAGS = {"observability": "--observability", "filter_mode": "--mode", "noise": "--noise",
                "snr_db": "--snr-db", "filter_seed": "--seed"}


def main(argv: Optional[list[str]] = None) -> int:
    """``evaluate bag ...``: returns 0 on success, 2 on a bad bag / bad arguments."""
    import torch

    from gr_drl_ros.core import filters
    from gr_drl_ros import paths
    from gr_drl_ros.core import recognizer
    from gr_drl_ros.core.td3 import ModelLoadError, load_policy

    ap, flags = build_parser()
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if args.threads < 1:
        ap.error(f"--threads must be >= 1, got {args.threads}")
    torch.set_num_threads(args.threads)
    try:
        flags.check(args)
        rcfg = recognizer.RecognizerConfig(**{name: getattr(args, name) for name in RECOGNIZER_FLAGS},
                                           reorder_tolerance_s=args.reorder_tolerance)
        fcfg = filters.FilterConfig(observability=args.observability, mode=args.mode, noise=args.noise,
                                    snr_db=args.snr_db, seed=args.seed)
        data = read_bag_data(args.bag, args.namespace)
        world_goals, world_ids = node_goals(args.world, data)
        policy = load_policy(args.model or paths.default_model())
        ev = evaluate_data(data, policy, rcfg, None if fcfg.passthrough else fcfg, world_goals, world_ids,
                           precision=args.precision)
        for p in ev.problems:
            print(f"evaluate bag: warning: {p}", file=sys.stderr)
    except (bag_io.BagError, ValueError, ModelLoadError, FileNotFoundError) as e:
        print(f"evaluate bag: {e}", file=sys.stderr)
        return 2
    name = Path(args.bag).name
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(ev, out / "posteriors.csv")
        if args.plot:
            write_plot(ev, out / "posteriors.png", f"{name}: {args.measure}")
    p_final = ev.posteriors[-1]
    res = {"bag": str(args.bag), "observations": int(len(ev.t)), "delivered": int(ev.delivered.sum()),
           "measure": args.measure, "precision": args.precision, "final": ev.final_id, "p_final": float(np.max(p_final)),
           "true_goal": ev.true_goal_id, "correct": ev.correct,
           "recorded_max_abs_diff": ev.recorded_max_abs_diff, "recorded_matched": ev.n_matched}
    if args.json:
        print(json.dumps(res))
    else:
        ids = ev.goal_ids[-1]
        print(f"bag {name}: {len(ev.t)} observations ({int(ev.delivered.sum())} delivered), "
              f"{ev.t[-1] - ev.t[0]:.1f} s, measure {args.measure}")
        print("final posterior: " + "  ".join(f"{g}={p:.3f}" for g, p in zip(ids, p_final)))
        verdict = "unknown true goal" if ev.correct is None else ("correct" if ev.correct else "WRONG")
        print(f"final answer: {ev.final_id}; true goal: {ev.true_goal_id or '?'} -> {verdict}")
        if ev.recorded_max_abs_diff is not None:
            print(f"vs the live node's goal_estimate: {ev.n_matched} matched, "
                  f"max |offline - live| = {ev.recorded_max_abs_diff:.2e}")
            if ev.recorded_max_abs_diff > 1e-3:
                print("  (large: the live node probably ran other settings or another model; give them with "
                      "--model/--measure/--critic-head/--temperature/... to reproduce it)")
        if args.out:
            print(f"wrote {Path(args.out) / 'posteriors.csv'}" + (" and posteriors.png" if args.plot else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
