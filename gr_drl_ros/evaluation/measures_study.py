"""Side-by-side study of the recogniser's measures on observed robots that are not its policy,
on maps it never saw (issue "critic-based default measure", protocol of "the honest protocol").

For every measure (and the cost baselines, fast marching and 8-connected Dijkstra, the baseline with value progress
added, and the two reference floors ``nearest`` and ``heading`` of
:mod:`gr_drl_ros.core.reference`) the fitted settings are chosen **once** on *tuning* trials, in layouts of the training
world family (``sim_bridge/worlds/train.yaml``: its arena, robot, laser and obstacle sizes,
with seeded obstacle draws and five seeded candidate goals, see :func:`tuning_world`), and
then used unchanged on the *scored* trials of every evaluation map. Nothing of an evaluation
map enters the fit. The fit minimises the online log loss (mean ``-log p(true goal)`` at
10 %, ..., 100 % of each tuning drive) over the posterior temperature, and over beta (the
``boltzmann`` measure) or the progress weight (mixtures) on small grids.

The observed robot is either another trained policy (``--agent td3:PATH``, driven by the
navigator core exactly as the recogniser's own policy would be) or recorded trajectory sets
(``--trajectories DIR``: ``<world>.npz`` files of :class:`TrajectorySet`, one per tuning
world and evaluation map, written by any external driver with :func:`tuning_worlds` for the
tuning layouts).

Full observability, no noise; ties are not right; recognition time censored (unrecognised
trials at their end). The printed table has one row per candidate with online accuracy,
accuracy at 50 %, censored recognition time and online log loss over the static maps and
over the dynamic maps.

Run (background, a few minutes on two cores)::

    python -m gr_drl_ros.evaluation.measures_study --agent td3:models/gr_drl_td3_seed1.pt
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros import paths
from gr_drl_ros.core import metrics
from gr_drl_ros.core.baselines import CostConfig, CostRecognizer, OccupancyGrid, distance_field
from gr_drl_ros.core.recognizer import MEASURES, RecognizerConfig, posteriors_from_scores, score_batch
from gr_drl_ros.core.reference import REFERENCE_RECOGNIZERS
from gr_drl_ros.evaluation.agents import ZooAgent
from gr_drl_ros.evaluation.trajectories import TrajectorySet, load_or_generate
from sim_bridge.world_config import WorldConfig, WorldConfigError, load_world, parse_world

log = logging.getLogger(__name__)

EVAL_WORLDS = ("eval_rooms", "eval_corridor", "eval_clutter",
               "eval_rooms_dynamic", "eval_corridor_dynamic", "eval_clutter_dynamic")
#: the candidates of the table: recogniser measures, then the map-based ones, then the floors
CANDIDATES = ("likelihood", "advantage", "maxutil", "boltzmann", "progress", "progress_facing",
              "likelihood+progress", "likelihood+progress_facing", "boltzmann+progress_facing",
              "fmm", "fmm+progress_facing", "dijkstra8") + tuple(REFERENCE_RECOGNIZERS)
TEMPERATURES = np.geomspace(1e-2, 1e3, 61)
BETAS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
#: progress weights of a mixture (Q units of progress per unit of the action measure)
WEIGHTS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0)
#: progress weights beside the cost baseline (per unit of Q, in units of log-probability)
COST_WEIGHTS = (0.003, 0.01, 0.03, 0.1, 0.3, 1.0)


# ---- tuning layouts ---------------------------------------------------------------------


def tuning_world(seed: int, dynamic: bool, n_goals: int = 5) -> WorldConfig:
    """A fixed layout of the training world family: train.yaml's arena, robot and laser, its
    random obstacle count and sizes drawn with ``seed``, ``n_goals`` free, mutually reachable
    goals at least 1 m apart and 2-8 m from a free start region; ``dynamic`` adds three
    moving obstacles of train.yaml's kind.

    Raises:
        RuntimeError: no valid layout within 200 draws (the seed's obstacles block too much).
    """
    base = load_world("train")
    a, ro = base.arena, base.random_obstacles
    rng = np.random.default_rng(10_000 + seed)
    for _ in range(200):
        obstacles = []
        for _ in range(int(rng.integers(ro.count_min, ro.count_max + 1))):
            s = rng.uniform(ro.size_min, ro.size_max, 2)
            x = float(rng.uniform(a.x_min + s[0] / 2, a.x_max - s[0] / 2))
            y = float(rng.uniform(a.y_min + s[1] / 2, a.y_max - s[1] / 2))
            if rng.random() < 0.5:
                obstacles.append({"type": "box", "x": x, "y": y, "size": [float(s[0]), float(s[1])],
                                  "yaw": float(rng.uniform(-math.pi, math.pi))})
            else:
                obstacles.append({"type": "cylinder", "x": x, "y": y, "radius": float(s[0] / 2)})
        sx, sy = rng.uniform(a.x_min + 1.0, a.x_max - 1.8), rng.uniform(a.y_min + 1.0, a.y_max - 1.8)
        doc = {"name": f"tune{seed}{'_dynamic' if dynamic else ''}",
               "arena": {"x": [a.x_min, a.x_max], "y": [a.y_min, a.y_max]},
               "robot": {"radius": base.robot.radius, "v_max": base.robot.v_max, "omega_max": base.robot.omega_max},
               "laser": {"beams": base.laser.beams, "fov": base.laser.fov, "range_min": base.laser.range_min,
                         "range_max": base.laser.range_max},
               "obstacles": obstacles, "start_region": {"x": [sx, sx + 0.8], "y": [sy, sy + 0.8]},
               "goal_tolerance": base.goal_tolerance, "dt": base.dt, "seed": seed,
               "goals": [{"name": "G1", "x": 0.0, "y": 0.0}]}
        if dynamic:
            m = base.moving
            doc["moving_obstacles"] = {"count": 3, "radius": m.radius, "speed_min": m.speed_min,
                                       "speed_max": m.speed_max, "turn_noise": m.turn_noise}
        try:  # the world check refuses a start region the obstacles leave no room in: draw again
            grid = OccupancyGrid.from_world(parse_world(doc), 0.1, base.robot.radius + 0.1)
        except WorldConfigError:
            continue
        corners = [(sx, sy), (sx + 0.8, sy), (sx, sy + 0.8), (sx + 0.8, sy + 0.8), (sx + 0.4, sy + 0.4)]
        if any(grid.occ[grid.cell(*c)] for c in corners):
            continue
        field = distance_field(grid, (sx + 0.4, sy + 0.4), "fmm")
        goals: list = []
        for _ in range(400):
            g = rng.uniform([a.x_min + 0.5, a.y_min + 0.5], [a.x_max - 0.5, a.y_max - 0.5])
            d = field[grid.cell(*g)]
            if not (np.isfinite(d) and 2.0 <= d <= 8.0) or grid.occ[grid.cell(*g)]:
                continue
            if all(math.hypot(g[0] - h[0], g[1] - h[1]) >= 1.0 for h in goals):
                goals.append((float(g[0]), float(g[1])))
            if len(goals) == n_goals:
                break
        if len(goals) == n_goals:
            doc["goals"] = [{"name": f"G{i + 1}", "x": x, "y": y} for i, (x, y) in enumerate(goals)]
            return parse_world(doc)
    raise RuntimeError(f"no valid tuning layout for seed {seed}")


def tuning_worlds(n: int, dynamic: bool) -> list[WorldConfig]:
    """The ``n`` tuning layouts (seeds 0..n-1, static or dynamic)."""
    return [tuning_world(s, dynamic) for s in range(n)]


# ---- scoring ----------------------------------------------------------------------------


def _fraction_rows(ts: TrajectorySet, i: int) -> np.ndarray:
    """Row of trial i's posterior at each of metrics.FRACTIONS (every step delivered)."""
    tr_t = ts.t[ts.offsets[i]:ts.offsets[i + 1]]
    d = ts.duration(i)
    return np.array([int(np.searchsorted(tr_t, f * d + 1e-9, side="right")) - 1 for f in metrics.FRACTIONS])


class TrialScores:
    """Per-trial inputs of the posterior for one candidate on one trajectory set: the running
    score parts (so a temperature or weight is a cheap re-softmax)."""

    def __init__(self, ts: TrajectorySet, parts: list[np.ndarray]):
        self.ts, self.parts = ts, parts  # parts[i]: (K_parts, T_i, G) running parts of trial i
        self.rows = [_fraction_rows(ts, i) for i in range(len(ts))]


def parse_candidate(cand: str) -> tuple[str, int]:
    """A candidate's measure and ``boltzmann`` action grid: ``NAME`` or ``NAME@N`` (an N x N grid;
    default :attr:`RecognizerConfig.action_grid`).

    Raises:
        ValueError: an unknown name, or a grid that is not an integer >= 2 on a ``boltzmann`` measure.
    """
    name, at, grid = cand.partition("@")
    if name not in CANDIDATES and name not in MEASURES:
        raise ValueError(f"unknown candidate '{cand}' (known: {', '.join(CANDIDATES)}, optionally @GRID)")
    if not at:
        return name, RecognizerConfig.action_grid
    if not name.startswith("boltzmann") or not grid.isdigit() or int(grid) < 2:
        raise ValueError(f"candidate '{cand}': @GRID is an integer >= 2 on a boltzmann measure")
    return name, int(grid)


def running_parts(policy, ts: TrajectorySet, measure: str, beta: float,
                  grid_size: int = RecognizerConfig.action_grid, forgetting: float = 0.0,
                  step_scores: Optional[list] = None) -> TrialScores:
    """Running scores of a GR_DRL measure per trial, split into (action part, progress part)
    for a mixture so the weight can be fitted after scoring; ``step_scores`` (one
    :func:`score_batch` result per trial, from :func:`step_scores_of`) skips the scoring."""
    scores = step_scores if step_scores is not None else step_scores_of(policy, ts, measure, beta, grid_size)
    out = []
    for sc in scores:
        if "+" in measure:
            act, prog = measure.split("+")
            ra = posteriors_from_scores(sc[:, 0], RecognizerConfig(measure=act, forgetting=forgetting))[0]
            rp = posteriors_from_scores(sc, RecognizerConfig(measure=measure, progress_weight=1.0,
                                                             forgetting=forgetting))[0] - ra
            out.append(np.stack([ra, rp]))
        else:
            out.append(posteriors_from_scores(sc, RecognizerConfig(measure=measure, forgetting=forgetting))[0][None])
    return TrialScores(ts, out)


def step_scores_of(policy, ts: TrajectorySet, measure: str, beta: float,
                   grid_size: int = RecognizerConfig.action_grid) -> list:
    """The per-step scores (:func:`score_batch`) of every trial."""
    out = []
    for i in range(len(ts)):
        tr = ts.trial(i)
        out.append(score_batch(policy, tr["ranges"], tr["pose"], tr["prev_cmd"], tr["cmd"], ts.goals, measure,
                               beta=beta, grid_size=grid_size))
    return out


def cost_parts(world: WorldConfig, ts: TrajectorySet, progress: Optional[TrialScores] = None,
               planner: str = "fmm") -> TrialScores:
    """The cost baseline's cost differences per trial (negated, so that like a running score
    higher is better; fast marching, or ``planner``), with the value progress beside them when
    given."""
    rec = CostRecognizer(world, ts.goals, CostConfig(planner=planner))
    out = []
    for i in range(len(ts)):
        delta = rec.cost_differences(ts.trial(i)["pose"])
        parts = [-delta] if progress is None else [-delta, progress.parts[i][0]]
        out.append(np.stack(parts))
    return TrialScores(ts, out)


def reference_parts(ts: TrajectorySet, name: str) -> TrialScores:
    """A reference recogniser's costs of every pose per trial (negated, so that like a running
    score higher is better): the study's posterior of them over a temperature is the
    recogniser's own (uniform prior)."""
    rec = REFERENCE_RECOGNIZERS[name](ts.goals)
    return TrialScores(ts, [-rec.costs(ts.trial(i)["pose"])[None] for i in range(len(ts))])


def posterior(parts: np.ndarray, temperature: float, weight: float, sigmoid: bool) -> np.ndarray:
    """(T, G) posteriors from running parts: part 0 over the temperature (as a Boltzmann
    sigmoid of the cost difference for the cost baseline), plus ``weight`` times part 1."""
    z = parts[0] / temperature
    if sigmoid:
        z = -np.logaddexp(0.0, -z)
    if parts.shape[0] > 1:
        z = z + weight * parts[1]
    z = z - z.max(-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(-1, keepdims=True)


def online_log_loss(sc: TrialScores, temperature: float, weight: float, sigmoid: bool) -> float:
    losses = []
    for i, parts in enumerate(sc.parts):
        p = posterior(parts[:, sc.rows[i]], temperature, weight, sigmoid)
        losses.append(-np.log(np.clip(p[:, int(sc.ts.true_goal[i])], 1e-12, 1.0)))
    return float(np.mean(losses))


def fit(scs: Sequence[TrialScores], sigmoid: bool) -> tuple[float, float, float]:
    """(temperature, weight, online log loss) minimising the pooled tuning online log loss."""
    two = scs[0].parts[0].shape[0] > 1
    best = (float("inf"), 1.0, 1.0)
    for w in ((COST_WEIGHTS if sigmoid else WEIGHTS) if two else (1.0,)):
        for t in TEMPERATURES:
            # in a mixture the weight multiplies the progress part in units of the posterior
            loss = float(np.mean([online_log_loss(s, t, w / t if two and not sigmoid else w, sigmoid)
                                  for s in scs]))
            if loss < best[0]:
                best = (loss, float(t), float(w))
    return best[1], best[2], best[0]


def summary(sc: TrialScores, temperature: float, weight: float, sigmoid: bool) -> dict:
    traces = []
    two = sc.parts[0].shape[0] > 1
    w = weight / temperature if two and not sigmoid else weight
    for i, parts in enumerate(sc.parts):
        tr = sc.ts.trial(i)
        traces.append(metrics.Trace(tr["t"], posterior(parts, temperature, w, sigmoid), tr["true_goal"],
                                    tr["duration"]))
    return metrics.summarise(traces)


# ---- trajectories -----------------------------------------------------------------------


def trajectory_sets(agent: Optional[str], traj_dir: Optional[Path], worlds: Sequence[WorldConfig],
                    n_trials: int, seed0: int, cache: Path) -> list[TrajectorySet]:
    """One trajectory set per world: rolled out with ``agent`` (an agent of the zoo) or read from
    ``traj_dir/<world name>.npz``."""
    out = []
    for w in worlds:
        if traj_dir is not None:
            path = traj_dir / f"{w.name}.npz"
            if not path.is_file():
                raise FileNotFoundError(f"no trajectory set for world '{w.name}': {path}")
            ts = TrajectorySet.load(path)
            if len(ts) > n_trials:
                ts = _first(ts, n_trials)
        else:
            ts, _, _ = load_or_generate(w, w.goals, agent, n_trials, cache, seed0=seed0, workers=1)
        out.append(ts)
    return out


def _first(ts: TrajectorySet, n: int) -> TrajectorySet:
    end = int(ts.offsets[n])
    return replace(ts, seeds=ts.seeds[:n], true_goal=ts.true_goal[:n], event=ts.event[:n],
                   offsets=ts.offsets[:n + 1], t=ts.t[:end], pose=ts.pose[:end], ranges=ts.ranges[:end],
                   prev_cmd=ts.prev_cmd[:end], cmd=ts.cmd[:end], moving=ts.moving[:end])


# ---- the study --------------------------------------------------------------------------


def study(policy, tune: dict, scored: dict, candidates: Sequence[str], progress_cb=None,
          forgettings: Sequence[float] = (0.0,)) -> dict:
    """Fit every candidate on ``tune`` ({"static": [(world, ts)], "dynamic": [...]}), score
    it on ``scored`` ({world name: (world, ts)}); the fit is shared by static and dynamic
    (one deployed setting). A GR_DRL candidate's fit also chooses its ``forgetting`` among
    ``forgettings``."""
    results: dict = {}
    tune_all = tune["static"] + tune["dynamic"]
    for cand in candidates:
        t0 = time.perf_counter()
        sigmoid = cand.startswith(("fmm", "dijkstra8"))
        cache_prog: dict = {}
        cache_steps: dict = {}

        def parts_for(world, ts, beta, forgetting=0.0):
            if cand in ("fmm", "dijkstra8"):
                return cost_parts(world, ts, planner=cand)
            if cand in REFERENCE_RECOGNIZERS:
                return reference_parts(ts, cand)
            if cand.startswith("fmm+"):
                key = id(ts)
                if key not in cache_prog:
                    cache_prog[key] = running_parts(policy, ts, cand.split("+", 1)[1], 1.0)
                return cost_parts(world, ts, cache_prog[key])
            measure, grid = parse_candidate(cand)
            key = (id(ts), beta)
            if key not in cache_steps:
                cache_steps[key] = step_scores_of(policy, ts, measure, beta, grid)
            return running_parts(policy, ts, measure, beta, grid, forgetting, cache_steps[key])

        best = None
        grdrl = not sigmoid and cand not in REFERENCE_RECOGNIZERS
        for forgetting in (forgettings if grdrl else (0.0,)):
            for beta in (BETAS if cand.startswith("boltzmann") else (1.0,)):
                scs = [parts_for(w, ts, beta, forgetting) for w, ts in tune_all]
                t, wgt, loss = fit(scs, sigmoid)
                if best is None or loss < best["tune_log_loss"]:
                    best = {"beta": beta, "temperature": t, "weight": wgt, "forgetting": forgetting,
                            "tune_log_loss": loss}
        cells = {}
        for name, (w, ts) in scored.items():
            s = summary(parts_for(w, ts, best["beta"], best.get("forgetting", 0.0)), best["temperature"],
                        best["weight"], sigmoid)
            cells[name] = {k: s[k] for k in ("n", "online_accuracy", "accuracy_at", "log_loss_online", "top1",
                                             "recognition_time_s", "recognised_rate")}
        results[cand] = {"fit": best, "cells": cells, "seconds": round(time.perf_counter() - t0, 1)}
        if progress_cb:
            progress_cb(cand, results[cand])
    return results


def _mean(cells: dict, names: Sequence[str], key) -> float:
    return float(np.mean([key(cells[n]) for n in names if n in cells]))


def render(results: dict, scored_names: Sequence[str]) -> str:
    static = [n for n in scored_names if not n.endswith("_dynamic")]
    dynamic = [n for n in scored_names if n.endswith("_dynamic")]
    cols = [("online acc", lambda c: c["online_accuracy"]), ("acc @50 %", lambda c: c["accuracy_at"]["0.5"]),
            ("recognition time s", lambda c: c["recognition_time_s"]["mean"]),
            ("online log loss", lambda c: c["log_loss_online"]), ("final top-1", lambda c: c["top1"])]
    lines = ["| candidate | fitted (T, beta, w) | " + " | ".join(f"{h} static / dynamic" for h, _ in cols) + " |",
             "|---|---|" + "---|" * len(cols)]
    for cand, r in results.items():
        f = r["fit"]
        fitted = f"{f['temperature']:.3g}, {f['beta']:g}, {f['weight']:g}" + \
            (f", forgetting {f['forgetting']:g}" if f.get("forgetting") else "")
        cells = " | ".join(f"{_mean(r['cells'], static, k):.2f} / {_mean(r['cells'], dynamic, k):.2f}"
                           for _, k in cols)
        lines.append(f"| {cand} | {fitted} | {cells} |")
    return "\n".join(lines)


def render_per_map(results: dict, scored_names: Sequence[str]) -> str:
    """Online accuracy / online log loss per candidate and evaluation map."""
    lines = ["| candidate | " + " | ".join(scored_names) + " |", "|---|" + "---|" * len(scored_names)]
    for cand, r in results.items():
        cells = " | ".join(f"{r['cells'][n]['online_accuracy']:.2f} / {r['cells'][n]['log_loss_online']:.2f}"
                           for n in scored_names)
        lines.append(f"| {cand} | {cells} |")
    return "\n".join(lines)


def _candidates_and_forgettings(args: argparse.Namespace) -> tuple[list, list]:
    """--candidates and --forgetting, checked.

    Raises:
        ValueError: naming the flag and what is wrong.
    """
    cands = [c for c in args.candidates.split(",") if c]
    for c in cands:
        try:
            parse_candidate(c)
        except ValueError as e:
            raise ValueError(f"--candidates: {e}") from None
    try:
        forgettings = [float(x) for x in args.forgetting.split(",") if x]
        for f in forgettings:
            RecognizerConfig(forgetting=f)
    except ValueError as e:
        raise ValueError(f"--forgetting {args.forgetting}: {e}") from None
    return cands, forgettings


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="measures_study", description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--agent", default="td3:models/gr_drl_td3_seed1.pt",
                     help="observed robot, an agent of the zoo: td3:PATH, planner, dwa, teleop, self "
                     "(default: the second shipped policy)")
    src.add_argument("--trajectories", type=Path, default=None,
                     help="directory of <world>.npz trajectory sets (an external driver's)")
    ap.add_argument("--model", default=None, help="the recogniser's checkpoint (default: the shipped model)")
    ap.add_argument("--tune-agent", action="append", default=None, metavar="SPEC",
                    help="a driver of the tuning trials (repeatable; pooled): fit once over these, never "
                    "the evaluation instances, e.g. the tuning set of critic_refit (default: the observed "
                    "robot itself, on the tuning layouts)")
    ap.add_argument("--tune-layouts", type=int, default=3, help="tuning layouts per variant (static, dynamic)")
    ap.add_argument("--tune-trials", type=int, default=5, help="trials per tuning layout")
    ap.add_argument("--trials", type=int, default=60, help="scored trials per evaluation map")
    ap.add_argument("--worlds", default=",".join(EVAL_WORLDS), help="comma-separated evaluation maps")
    ap.add_argument("--candidates", default=",".join(CANDIDATES),
                    help="comma-separated candidates; NAME@N runs a boltzmann measure on an N x N action grid")
    ap.add_argument("--forgetting", default="0", metavar="LIST",
                    help="comma-separated forgetting values the fit of each GR_DRL candidate chooses from")
    ap.add_argument("--cache", type=Path, default=Path("out/study_cache"), help="trajectory cache")
    ap.add_argument("--json", type=Path, default=None, help="also write the results as JSON here")
    ap.add_argument("--from-json", type=Path, default=None,
                    help="print the tables of a finished study's --json file and exit")
    args = ap.parse_args(argv)
    if args.from_json is not None:
        doc = json.loads(args.from_json.read_text())
        names = list(next(iter(doc["results"].values()))["cells"])
        print(render(doc["results"], names))
        print()
        print("online accuracy / online log loss per map")
        print(render_per_map(doc["results"], names))
        return 0
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    log.setLevel(logging.INFO)
    import torch

    from gr_drl_ros.core.td3 import load_policy

    torch.set_num_threads(1)
    try:
        cands, forgettings = _candidates_and_forgettings(args)
    except ValueError as e:
        print(f"measures_study: {e}", file=sys.stderr)
        return 2
    policy = load_policy(paths.resolve(args.model or paths.default_model()))
    agent = None
    if args.trajectories is None:
        agent = ZooAgent(args.agent, str(policy.path))
        try:
            agent.identity()  # a bad spec is refused here, naming it
        except (ValueError, FileNotFoundError) as e:
            print(f"measures_study: --agent {args.agent}: {e}", file=sys.stderr)
            return 2
    tune = {}
    tune_agents = [ZooAgent(spec, str(policy.path)) for spec in args.tune_agent or ()]
    for variant, dyn in (("static", False), ("dynamic", True)):
        ws = tuning_worlds(args.tune_layouts, dyn)
        # tuning trials take seeds far from the scored ones
        if tune_agents:
            tune[variant] = [pair for ta in tune_agents for pair in
                             zip(ws, trajectory_sets(ta, None, ws, args.tune_trials, 50_000, args.cache))]
        else:
            tune[variant] = list(zip(ws, trajectory_sets(agent, args.trajectories, ws, args.tune_trials, 50_000,
                                                         args.cache)))
    ev = [load_world(n) for n in args.worlds.split(",") if n]
    scored = {w.name: (w, ts) for w, ts in zip(ev, trajectory_sets(agent, args.trajectories, ev, args.trials, 0,
                                                                    args.cache))}
    for name, (_, ts) in scored.items():
        log.info("%s: %d trials, %s", name, len(ts), ts.event_counts())
    results = study(policy, tune, scored, cands,
                    lambda c, r: log.info("%s fitted %s in %.0f s", c, r["fit"], r["seconds"]), forgettings or (0.0,))
    print(f"observed robot: {args.trajectories or args.agent}; recogniser model: {policy.path}; "
          f"tuning: {args.tune_layouts} static + {args.tune_layouts} dynamic training-family layouts x "
          f"{args.tune_trials} trials of {', '.join(args.tune_agent) if args.tune_agent else 'the same robot'}; scored: {args.trials} trials per map on {', '.join(scored)}")
    print(render(results, list(scored)))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": vars(args) | {"cache": str(args.cache), "json": str(args.json),
                                                               "trajectories": str(args.trajectories)},
                                         "results": results}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
