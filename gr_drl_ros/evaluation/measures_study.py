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
``boltzmann`` measure) or the progress weight (mixtures) on small grids. A *joint* candidate
(``maxutil+advantage+nearest``: three or more parts, :func:`is_joint`) has every part's weight
fitted together, exactly (the log loss is convex in them, :func:`fit_joint`). With
``--validate-family`` every fit is also scored on held-out layouts of the procedural training
family (the validation log loss): the candidates are chosen by data their fit did not see,
and still no evaluation map is read.

The observed robot is either another trained policy (``--agent td3:PATH``, driven by the
navigator core exactly as the recogniser's own policy would be) or recorded trajectory sets
(``--trajectories DIR``: ``<world>.npz`` files of :class:`TrajectorySet`, one per tuning
world and evaluation map, written by any external driver with :func:`tuning_worlds` for the
tuning layouts).

By default the recogniser sees every step as recorded (full observability, no noise).
``--conditions`` names conditions of the sweep (:mod:`gr_drl_ros.evaluation.conditions`):
every tuning and scored trial is then seen under each of them through the sweep's own filter
(:func:`gr_drl_ros.evaluation.jobs.filtered_trial`, seeded per trial and condition; the tuning
trials with seeds of their own), scored from the observed values, its posterior read at the
delivered steps, and the fit minimises the tuning log loss pooled over all conditions.

Ties are not right; recognition time censored (unrecognised trials at their end). The printed
table (:mod:`gr_drl_ros.evaluation.study_report`) has one row per candidate with online
accuracy, accuracy at 50 %, censored recognition time and online log loss over the static
maps and over the dynamic maps; under conditions, one such table for the noise-free conditions, one
for the noisy ones and one pooled, and a table with each forgetting's own fit. ``--forgetting`` and
``--hold`` (:attr:`RecognizerConfig.hold_below`) list the values a GR_DRL candidate's fit chooses
from, every pair with its own temperature.

Run (background, a few minutes on two cores)::

    python -m gr_drl_ros.evaluation.measures_study --agent td3:models/gr_drl_td3_seed1.pt
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros import paths
from gr_drl_ros.core.recognizer import MEASURES, RecognizerConfig
from gr_drl_ros.core.reference import REFERENCE_RECOGNIZERS
from gr_drl_ros.evaluation.agents import ZooAgent
from gr_drl_ros.evaluation.conditions import Condition, parse_conditions
from gr_drl_ros.evaluation.study_report import (render, render_forgettings, render_groups, render_per_map,
                                                render_validation)
# the study's scoring and layouts, importable from here as before the split
from gr_drl_ros.evaluation.study_scoring import (COST_WEIGHTS, TEMPERATURES,  # noqa: F401
                                                 WEIGHTS, Observed, TrialScores, condition_indices, cost_parts,
                                                 geodesic_heading_parts,
                                                 fit, fit_joint, mean_log_loss, online_log_loss, posterior,
                                                 reference_parts,
                                                 running_parts, step_scores_of, summary)
from gr_drl_ros.evaluation.trajectories import TrajectorySet, load_or_generate
from gr_drl_ros.evaluation.tuning import TUNE_FILTER_OFFSET
from gr_drl_ros.evaluation.tuning_layouts import tuning_world, tuning_worlds  # noqa: F401
from sim_bridge.world_config import WorldConfig, load_world

log = logging.getLogger(__name__)

EVAL_WORLDS = ("eval_rooms", "eval_corridor", "eval_clutter",
               "eval_rooms_dynamic", "eval_corridor_dynamic", "eval_clutter_dynamic")
#: the candidates of the table: recogniser measures, then the map-based ones, then the floors
CANDIDATES = ("likelihood", "advantage", "maxutil", "boltzmann", "progress", "progress_facing",
              "likelihood+progress", "likelihood+progress_facing", "boltzmann+progress_facing",
              "fmm", "fmm+progress_facing", "fmm+maxutil", "dijkstra8", "maxutil+heading",
              "maxutil+nearest", "geoheading", "maxutil+geoheading", "maxutil+advantage+nearest") \
    + tuple(REFERENCE_RECOGNIZERS)
#: the parts a joint candidate ``A+B+...`` (three or more, :func:`is_joint`) is made of: GR_DRL measures'
#: running scores with the candidate's forgetting and hold, and pose terms, each part's weight fitted
#: jointly (:func:`fit_joint`); ``maxutil+advantage+nearest`` is what the node runs with ``advantage_weight``
#: and ``distance_weight`` (docs/critic_study.md "Round 11")
JOINT_MEASURES = ("maxutil", "advantage", "likelihood", "progress", "progress_facing")
JOINT_POSE_TERMS = tuple(REFERENCE_RECOGNIZERS)


def is_joint(cand: str) -> bool:
    """Whether ``cand`` is a joint candidate: three or more known parts, a GR_DRL measure first
    (its weight is 1 / temperature), each part once."""
    names = cand.split("+")
    return len(names) >= 3 and names[0] in JOINT_MEASURES and len(set(names)) == len(names) and \
        all(n in JOINT_MEASURES or n in JOINT_POSE_TERMS for n in names)
BETAS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
#: the cost baselines alone (their planner by name); ``fmm+M`` puts a GR_DRL measure beside one
COST_CANDIDATES = ("fmm", "dijkstra8")
#: costs of the latest pose alone (no running score, nothing to forget): the reference floors and
#: ``geoheading`` (the heading against each goal's fast-marching path direction; a map); ``M+T``
#: puts a GR_DRL measure's running score beside one
POSE_TERMS = tuple(REFERENCE_RECOGNIZERS) + ("geoheading",)


# ---- candidates ---------------------------------------------------------------------------


def parse_candidate(cand: str) -> tuple[str, int]:
    """A candidate's measure and ``boltzmann`` action grid: ``NAME`` or ``NAME@N`` (an N x N grid;
    default :attr:`RecognizerConfig.action_grid`).

    Raises:
        ValueError: an unknown name, or a grid that is not an integer >= 2 on a ``boltzmann`` measure.
    """
    name, at, grid = cand.partition("@")
    if is_joint(name) and not at:
        return name, RecognizerConfig.action_grid
    if name not in CANDIDATES and name not in MEASURES:
        raise ValueError(f"unknown candidate '{cand}' (known: {', '.join(CANDIDATES)}, optionally @GRID; or "
                         f"three or more of {', '.join(JOINT_MEASURES + JOINT_POSE_TERMS)} joined by +, "
                         f"a measure first)")
    if not at:
        return name, RecognizerConfig.action_grid
    if not name.startswith("boltzmann") or not grid.isdigit() or int(grid) < 2:
        raise ValueError(f"candidate '{cand}': @GRID is an integer >= 2 on a boltzmann measure")
    return name, int(grid)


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


def _candidate_parts(policy, cand: str):
    """``parts_for(world, observed, beta, forgetting, hold) -> TrialScores`` of one candidate, with
    the per-step scores cached per observed set and beta (a forgetting or hold only re-sums them)."""
    cache_prog: dict = {}
    cache_steps: dict = {}
    cache_pose: dict = {}

    def pose_part(world, obs: Observed, name: Optional[str] = None) -> TrialScores:
        name = name or cand.rpartition("+")[2]
        if (id(obs), name) not in cache_pose:
            cache_pose[(id(obs), name)] = (geodesic_heading_parts(world, obs.ts, obs) if name == "geoheading"
                                           else reference_parts(obs.ts, name, obs))
        return cache_pose[(id(obs), name)]

    def running_of(obs: Observed, measure: str, forgetting: float, hold: float) -> TrialScores:
        if (id(obs), measure) not in cache_steps:
            cache_steps[(id(obs), measure)] = step_scores_of(policy, obs.ts, measure, 1.0, observed=obs)
        return running_parts(policy, obs.ts, measure, 1.0, forgetting=forgetting,
                             step_scores=cache_steps[(id(obs), measure)], observed=obs, hold_below=hold)

    def parts_for(world, obs: Observed, beta: float, forgetting: float = 0.0, hold: float = 0.0) -> TrialScores:
        if cand in COST_CANDIDATES:
            return cost_parts(world, obs.ts, planner=cand, observed=obs)
        if cand in POSE_TERMS:
            return pose_part(world, obs)
        if cand.startswith("fmm+"):  # the cost baseline beside a GR_DRL measure's running score
            key = (id(obs), forgetting, hold)
            if key not in cache_prog:
                cache_prog[key] = running_parts(policy, obs.ts, cand.split("+", 1)[1], 1.0, forgetting=forgetting,
                                                observed=obs, hold_below=hold)
            return cost_parts(world, obs.ts, cache_prog[key], observed=obs)
        if is_joint(cand):  # running scores of its measures and its pose terms, in its order
            parts = [pose_part(world, obs, m).parts if m in JOINT_POSE_TERMS else
                     running_of(obs, m, forgetting, hold).parts for m in cand.split("+")]
            return TrialScores(obs.ts, [np.concatenate([p[i] for p in parts]) for i in range(len(obs.ts))],
                               [obs.delivered(i) for i in range(len(obs.ts))])
        base, _, term = cand.rpartition("+")
        if term in POSE_TERMS:  # a GR_DRL measure's running score beside a pose term
            run = running_of(obs, base, forgetting, hold)
            return TrialScores(obs.ts, [np.concatenate([a, b]) for a, b in zip(run.parts, pose_part(world, obs).parts)],
                               run.delivered)
        measure, grid = parse_candidate(cand)
        key = (id(obs), beta)
        if key not in cache_steps:
            cache_steps[key] = step_scores_of(policy, obs.ts, measure, beta, grid, obs)
        return running_parts(policy, obs.ts, measure, beta, grid, forgetting, cache_steps[key], obs, hold)

    return parts_for


def _fit_at_forgetting(parts_for, tune_obs: list, cand: str, forgetting: float, sigmoid: bool,
                       by_condition: bool, hold: float = 0.0, prior_mixes: Sequence[float] = (0.0,)) -> dict:
    """The candidate's fit at one forgetting and hold: beta (``boltzmann``), temperature,
    weight and prior mix (among ``prior_mixes``) of the lowest pooled tuning log loss; with
    ``by_condition`` also that fit's loss per condition."""
    best, best_scs = None, None
    for beta in (BETAS if cand.startswith("boltzmann") else (1.0,)):
        scs = [parts_for(w, obs, beta, forgetting, hold) for w, obs in tune_obs]
        if is_joint(cand):
            (t, wgt, loss), mix = fit_joint(scs), 0.0
        else:
            t, wgt, loss, mix = fit(scs, sigmoid, prior_mixes)
        if best is None or loss < best["tune_log_loss"]:
            best, best_scs = {"beta": beta, "temperature": t, "weight": wgt, "forgetting": forgetting,
                              "hold_below": hold, "prior_mix": mix, "tune_log_loss": loss}, scs
    if by_condition:
        groups: dict = {}
        for (_, obs), sc in zip(tune_obs, best_scs):
            groups.setdefault(obs.condition.name, []).append(sc)
        best["tune_log_loss_by_condition"] = {name: mean_log_loss(scs, best["temperature"], best["weight"], sigmoid,
                                                                  best["prior_mix"])
                                              for name, scs in groups.items()}
    return best


def _observed_sets(tune_all: list, scored: dict, conditions: Optional[Sequence[Condition]]) -> tuple[list, dict]:
    """The tuning sets [(world, Observed)] and the scored cells {name: (world, Observed)} under
    every condition (cells named ``CONDITION/MAP``), or as recorded (cells named by map)."""
    if conditions is None:
        return [(w, Observed(ts)) for w, ts in tune_all], {n: (w, Observed(ts)) for n, (w, ts) in scored.items()}
    index = condition_indices(conditions)
    tune_obs = [(w, Observed(ts, c, TUNE_FILTER_OFFSET + k)) for w, ts in tune_all for c, k in zip(conditions, index)]
    scored_obs = {f"{c.name}/{n}": (w, Observed(ts, c, k)) for c, k in zip(conditions, index)
                  for n, (w, ts) in scored.items()}
    return tune_obs, scored_obs


def study(policy, tune: dict, scored: dict, candidates: Sequence[str], progress_cb=None,
          forgettings: Sequence[float] = (0.0,), conditions: Optional[Sequence[Condition]] = None,
          holds: Sequence[float] = (0.0,), prior_mixes: Sequence[float] = (0.0,),
          validation: Optional[dict] = None) -> dict:
    """Fit every candidate on ``tune`` ({"static": [(world, ts)], "dynamic": [...]}), score
    it on ``scored`` ({world name: (world, ts)}); the fit is shared by static and dynamic
    (one deployed setting). A GR_DRL candidate's fit also chooses its ``forgetting`` among
    ``forgettings`` and its ``hold_below`` among ``holds`` (with several, each pair's own fit and
    cells are kept under "forgettings"), and every candidate's fit its prior mix among
    ``prior_mixes`` (the weight of the uniform prior mixed into the posterior, a floor on every
    goal's probability; docs/critic_study.md "Round 10").

    Args:
        conditions: observation conditions (:mod:`gr_drl_ros.evaluation.conditions`): every
            tuning and scored trial is seen under each, through the sweep's filter
            (:class:`Observed`), the fit minimises the tuning log loss pooled over all of them,
            and the cells are named ``CONDITION/MAP``. None: every step as recorded, cells named
            by map.
        validation: held-out tuning sets of the same form as ``tune`` (other layouts of the
            training worlds, never an evaluation map): each candidate's fit is scored there too,
            under the same conditions (``fit["validation_log_loss"]``), to choose between
            candidates by data the fit did not see.
    """
    results: dict = {}
    tune_obs, scored_obs = _observed_sets(tune["static"] + tune["dynamic"], scored, conditions)
    val_obs = _observed_sets(validation["static"] + validation["dynamic"], {}, conditions)[0] if validation else []
    for cand in candidates:
        t0 = time.perf_counter()
        sigmoid = cand.startswith(COST_CANDIDATES)
        parts_for = _candidate_parts(policy, cand)
        # a GR_DRL measure, alone or beside the cost baseline (``fmm+M``), has a forgetting to fit
        grdrl = cand not in POSE_TERMS and cand not in COST_CANDIDATES
        fits = [_fit_at_forgetting(parts_for, tune_obs, cand, f, sigmoid, conditions is not None, h, prior_mixes)
                for f in (forgettings if grdrl else (0.0,)) for h in (holds if grdrl else (0.0,))]
        best = fits[int(np.argmin([f["tune_log_loss"] for f in fits]))]  # the first of equal losses
        if val_obs:
            best["validation_log_loss"] = mean_log_loss(
                [parts_for(w, obs, best["beta"], best["forgetting"], best["hold_below"]) for w, obs in val_obs],
                best["temperature"], best["weight"], sigmoid, best["prior_mix"])

        def cells_of(f: dict) -> dict:
            cells = {}
            for name, (w, obs) in scored_obs.items():
                s = summary(parts_for(w, obs, f["beta"], f["forgetting"], f["hold_below"]), f["temperature"],
                            f["weight"], sigmoid, f["prior_mix"])
                cells[name] = {k: s[k] for k in ("n", "online_accuracy", "accuracy_at", "log_loss_online", "top1",
                                                 "recognition_time_s", "recognised_rate")}
            return cells

        results[cand] = {"fit": best, "cells": cells_of(best)}
        if len(fits) > 1:
            results[cand]["forgettings"] = [{"fit": f, "cells": results[cand]["cells"] if f is best else cells_of(f)}
                                            for f in fits]
        results[cand]["seconds"] = round(time.perf_counter() - t0, 1)
        if progress_cb:
            progress_cb(cand, results[cand])
    return results


def _setting_list(text: str, flag: str, field: str) -> list:
    """The comma-separated values of ``flag``, each a valid ``RecognizerConfig.<field>``.

    Raises:
        ValueError: naming the flag and what is wrong.
    """
    try:
        values = [float(x) for x in text.split(",") if x]
        for v in values:
            RecognizerConfig(**{field: v})
    except ValueError as e:
        raise ValueError(f"{flag} {text}: {e}") from None
    return values


def _checked_lists(args: argparse.Namespace) -> tuple[list, list, Optional[list], list, list]:
    """--candidates, --forgetting, --conditions (None when not given), --hold and --prior-mix, checked.

    Raises:
        ValueError: naming the flag and what is wrong.
    """
    cands = [c for c in args.candidates.split(",") if c]
    for c in cands:
        try:
            parse_candidate(c)
        except ValueError as e:
            raise ValueError(f"--candidates: {e}") from None
    forgettings = _setting_list(args.forgetting, "--forgetting", "forgetting")
    holds = _setting_list(args.hold, "--hold", "hold_below")
    try:
        mixes = [float(x) for x in args.prior_mix.split(",") if x]
    except ValueError as e:
        raise ValueError(f"--prior-mix {args.prior_mix}: {e}") from None
    bad = [m for m in mixes if not 0.0 <= m < 1.0]  # NaN fails the test too
    if bad:
        raise ValueError(f"--prior-mix {args.prior_mix}: a prior mix is in [0, 1), not {bad[0]!r}")
    conditions = None
    if args.conditions is not None:
        try:
            conditions = parse_conditions(args.conditions)
        except ValueError as e:
            raise ValueError(f"--conditions {args.conditions}: {e}") from None
    return cands, forgettings, conditions, holds, mixes


def _print_tables(results: dict, maps: Sequence[str], conditions: Optional[Sequence[Condition]]) -> None:
    """The study's tables: by condition group and per forgetting under conditions, else the
    main table (``maps``: the evaluation maps)."""
    if conditions is None:
        print(render(results, maps))
        return
    print(render_groups(results, conditions, maps))
    print()
    print("each forgetting's own fit; scored cells averaged over every map")
    print(render_forgettings(results, conditions, maps))


def _print_from_json(path: Path) -> int:
    doc = json.loads(path.read_text())
    names = list(next(iter(doc["results"].values()))["cells"])
    if doc.get("conditions"):
        _print_tables(doc["results"], doc["maps"], parse_conditions(",".join(doc["conditions"])))
    else:
        print(render(doc["results"], names))
    print()
    print("online accuracy / online log loss per map")
    print(render_per_map(doc["results"], names))
    return 0


def _parser() -> argparse.ArgumentParser:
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
    ap.add_argument("--tune-family", action="store_true",
                    help="tune on layouts of the procedural training family (rooms, corridors, clutter, fields) "
                         "with goal sets to the evaluation maps' recipe (tuning_layouts.family_tuning_world) "
                         "instead of train.yaml's open arena")
    ap.add_argument("--tune-trials", type=int, default=5, help="trials per tuning layout")
    ap.add_argument("--validate-family", action="store_true",
                    help="also score every candidate's fit on held-out layouts of the procedural training family "
                         "(the --tune-family layouts, with the same tuning drivers and conditions): the validation "
                         "log loss, to choose between candidates by data the fit did not see; not with --tune-family")
    ap.add_argument("--trials", type=int, default=60, help="scored trials per evaluation map")
    ap.add_argument("--worlds", default=",".join(EVAL_WORLDS), help="comma-separated evaluation maps")
    ap.add_argument("--candidates", default=",".join(CANDIDATES),
                    help="comma-separated candidates; NAME@N runs a boltzmann measure on an N x N action grid")
    ap.add_argument("--forgetting", default="0", metavar="LIST",
                    help="comma-separated forgetting values the fit of each GR_DRL candidate chooses from")
    ap.add_argument("--hold", default="0", metavar="LIST",
                    help="comma-separated hold_below values (m/s and rad/s; 0 = off) the fit of each GR_DRL "
                    "candidate chooses from, with the forgetting")
    ap.add_argument("--prior-mix", default="0", metavar="LIST",
                    help="comma-separated weights in [0, 1) of the uniform prior mixed into the posterior "
                    "(a floor of weight/goals on every goal's probability; 0 = off) the fit of every candidate "
                    "chooses from, each with its own temperature")
    ap.add_argument("--conditions", default=None, metavar="LIST",
                    help="comma-separated observation conditions of the sweep (sampling-100, gaussian-10db-100, "
                    "poisson-10db-50, ..., or all, observability, noise): every tuning and scored trial is seen "
                    "under each through the sweep's filter, and the fit pools the tuning log loss over them "
                    "(default: every step as recorded, no noise)")
    ap.add_argument("--cache", type=Path, default=Path("out/study_cache"), help="trajectory cache")
    ap.add_argument("--json", type=Path, default=None, help="also write the results as JSON here")
    ap.add_argument("--from-json", type=Path, default=None,
                    help="print the tables of a finished study's --json file and exit")
    return ap


def main(argv: Optional[list[str]] = None) -> int:
    args = _parser().parse_args(argv)
    if args.from_json is not None:
        return _print_from_json(args.from_json)
    try:
        cands, forgettings, conditions, holds, mixes = _checked_lists(args)
    except ValueError as e:
        print(f"measures_study: {e}", file=sys.stderr)
        return 2
    if args.validate_family and args.tune_family:
        print("measures_study: --validate-family scores the fit on the family layouts; with --tune-family it "
              "would score it on its own tuning data", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    log.setLevel(logging.INFO)
    import torch

    from gr_drl_ros.core.td3 import load_policy

    torch.set_num_threads(1)
    policy = load_policy(paths.resolve(args.model or paths.default_model()))
    agent = None
    if args.trajectories is None:
        agent = ZooAgent(args.agent, str(policy.path))
        try:
            agent.identity()  # a bad spec is refused here, naming it
        except (ValueError, FileNotFoundError) as e:
            print(f"measures_study: --agent {args.agent}: {e}", file=sys.stderr)
            return 2
    tune_agents = [ZooAgent(spec, str(policy.path)) for spec in args.tune_agent or ()]

    def tuning_sets(family: bool) -> dict:
        sets = {}
        for variant, dyn in (("static", False), ("dynamic", True)):
            ws = tuning_worlds(args.tune_layouts, dyn, family=family)
            # tuning trials take seeds far from the scored ones
            if tune_agents:
                sets[variant] = [pair for ta in tune_agents for pair in
                                 zip(ws, trajectory_sets(ta, None, ws, args.tune_trials, 50_000, args.cache))]
            else:
                sets[variant] = list(zip(ws, trajectory_sets(agent, args.trajectories, ws, args.tune_trials, 50_000,
                                                             args.cache)))
        return sets

    tune = tuning_sets(args.tune_family)
    validation = tuning_sets(True) if args.validate_family else None
    ev = [load_world(n) for n in args.worlds.split(",") if n]
    scored = {w.name: (w, ts) for w, ts in zip(ev, trajectory_sets(agent, args.trajectories, ev, args.trials, 0,
                                                                    args.cache))}
    for name, (_, ts) in scored.items():
        log.info("%s: %d trials, %s", name, len(ts), ts.event_counts())
    results = study(policy, tune, scored, cands,
                    lambda c, r: log.info("%s fitted %s in %.0f s", c, r["fit"], r["seconds"]), forgettings or (0.0,),
                    conditions, holds or (0.0,), mixes or (0.0,), validation)
    print(f"observed robot: {args.trajectories or args.agent}; recogniser model: {policy.path}; "
          f"tuning: {args.tune_layouts} static + {args.tune_layouts} dynamic "
          f"{'procedural-family' if args.tune_family else 'train.yaml arena'} layouts x "
          f"{args.tune_trials} trials of {', '.join(args.tune_agent) if args.tune_agent else 'the same robot'}; scored: {args.trials} trials per map on {', '.join(scored)}; conditions: "
          f"{', '.join(c.name for c in conditions) if conditions else 'every step as recorded'}")
    _print_tables(results, list(scored), conditions)
    if validation:
        print()
        print("validation on held-out procedural-family layouts (the fit did not see them):")
        print(render_validation(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": vars(args) | {"cache": str(args.cache), "json": str(args.json),
                                                               "trajectories": str(args.trajectories)},
                                         "maps": list(scored), "conditions": [c.name for c in conditions or ()],
                                         "results": results}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
