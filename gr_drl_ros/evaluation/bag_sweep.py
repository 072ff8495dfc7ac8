"""``evaluate sweep --bags PATH --world W``: recorded runs scored like simulated ones.

Every bag under ``PATH`` (a bag, or a directory of bags; repeatable) that names its true goal
(the ``true_goal`` / ``true_goal/name`` topics the recorder writes, matched to the world's
goals as ``evaluate bag`` does) becomes one trial of the sweep: the observations the live node
would have made of it (the node's bookkeeping, :func:`gr_drl_ros.evaluation.bag_feed.feed`,
the last goal set and run of the bag) stored as a trajectory set
(:class:`gr_drl_ros.evaluation.trajectories.TrajectorySet`, one trial per bag). From there the
sweep's own stages run unchanged: the conditions (observability, outages, sensor noise), every
recogniser, the temperatures fitted once on the world's simulated tuning trials (or fixed with
``--temperature``), the metrics of :mod:`gr_drl_ros.core.metrics` and the reports, so a user's
robot runs sit in tables shaped like the simulated ones. ``W`` is the map the bags were
recorded on (the cost baselines plan on it; its goals are the candidates).

Bags that cannot be a trial (no true goal, another goal set, no observation) are listed in the
JSON (``bags.skipped``) with the reason, and the sweep goes on with the rest. No rclpy.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np

from gr_drl_ros.evaluation.sweep import (SweepOptions, WorldTrajectories, _bar, _resolve_models, display_path,
                                         load_worlds, run_conditions, sweep_document, tune_temperatures,
                                         worker_pool, world_setup)


def is_bag(path: Path) -> bool:
    """A bag directory (metadata.yaml or .mcap files) or an ``.mcap`` file."""
    if path.is_file():
        return path.suffix == ".mcap"
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap")))


def find_bags(paths: Sequence[str]) -> list[Path]:
    """Each path as a bag, or the bags directly inside it, sorted by name.

    Raises:
        FileNotFoundError: a path that does not exist.
        ValueError: a path that is neither a bag nor holds one.
    """
    found = []
    for text in paths:
        p = Path(text)
        if not p.exists():
            raise FileNotFoundError(f"--bags {text}: no such file or directory")
        inner = [p] if is_bag(p) else sorted(c for c in p.iterdir() if is_bag(c)) if p.is_dir() else []
        if not inner:
            raise ValueError(f"--bags {text}: neither a bag (metadata.yaml, .mcap) nor a directory of bags")
        found += [b for b in inner if b not in found]
    return found


def _bag_trial(path: Path, goals: np.ndarray, ids: list, spec) -> dict:
    """One bag as a trial: its observations of the last goal set and run, the true goal index;
    or ``{"skipped": reason}``."""
    from gr_drl_ros.bags import io as bag_io
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.evaluation.bag import match_true_goal
    from gr_drl_ros.evaluation.bag_data import read_bag_data
    from gr_drl_ros.evaluation.bag_feed import feed

    try:
        data = read_bag_data(path)
        fed, sets = feed(data, spec, RecognizerConfig(), None, goals, ids)
    except (bag_io.BagError, ValueError) as e:
        return {"skipped": str(e)}
    if not len(fed.stamps):
        return {"skipped": "no observation could be made"}
    last_goals, last_ids = sets[int(fed.sets[-1])]
    if last_ids != list(ids) or not np.allclose(last_goals, goals, atol=1e-3):
        return {"skipped": f"its last goal set {last_ids} is not the world's {list(ids)}"}
    true_id = match_true_goal(data, last_goals, last_ids)
    if true_id is None:
        return {"skipped": "no true goal (true_goal or true_goal/name topic) among the world's goals"}
    rows = np.flatnonzero((fed.sets == fed.sets[-1]) & (fed.runs == fed.runs[-1]))
    stamps = fed.stamps[rows]
    return {"t": (stamps - stamps[0]) / 1e9, "pose": fed.poses[rows], "ranges": fed.ranges[rows],
            "prev_cmd": fed.prevs[rows], "cmd": fed.cmds[rows], "true_goal": ids.index(true_id),
            "true_id": true_id, "problems": list(data.problems)}


def bag_trajectories(bags: Sequence[Path], world, spec):
    """The bags as a :class:`~gr_drl_ros.evaluation.trajectories.TrajectorySet` of ``world``
    (one trial per usable bag) and the JSON record of what was taken and skipped.

    Raises:
        ValueError: no bag could be a trial (each one's reason named).
    """
    from gr_drl_ros.evaluation.drivers import EVENTS
    from gr_drl_ros.evaluation.trajectories import TrajectorySet

    ids = [g.name for g in world.goals]
    goals = np.array([[g.x, g.y] for g in world.goals], dtype=np.float64)
    trials, taken, skipped = [], [], []
    for path in bags:
        trial = _bag_trial(path, goals, ids, spec)
        if "skipped" in trial:
            skipped.append({"bag": display_path(path), "reason": trial["skipped"]})
            continue
        trials.append(trial)
        taken.append({"bag": display_path(path), "true_goal": trial["true_id"], "observations": len(trial["t"]),
                      "duration_s": round(float(trial["t"][-1]), 2), "problems": trial["problems"]})
    if not trials:
        raise ValueError("no bag could be scored: " + "; ".join(f"{s['bag']}: {s['reason']}" for s in skipped))
    steps = np.concatenate([np.diff(tr["t"]) for tr in trials])
    dt = float(np.median(steps)) if len(steps) else 0.1  # the duration of a trial is its steps times dt
    cat = (lambda k: np.concatenate([tr[k] for tr in trials]))
    n_steps = sum(len(tr["t"]) for tr in trials)
    ts = TrajectorySet(world=world.config.name, goal_names=ids, goals=goals, dt=dt,
                       seeds=np.arange(len(trials)), true_goal=np.array([tr["true_goal"] for tr in trials]),
                       event=np.full(len(trials), EVENTS.index("goal")),
                       offsets=np.concatenate([[0], np.cumsum([len(tr["t"]) for tr in trials])]),
                       t=cat("t"), pose=cat("pose"), ranges=cat("ranges").astype(np.float32), prev_cmd=cat("prev_cmd"),
                       cmd=cat("cmd"), moving=np.full((n_steps, 0, 2), np.nan), meta={"source": "bags"})
    return ts, {"taken": taken, "skipped": skipped}


def run_bag_sweep(options: SweepOptions, bag_paths: Sequence[str]) -> dict:
    """The sweep over recorded bags: writes ``sweep.json`` (with a ``bags`` record) and the
    reports into ``options.out``; returns the document.

    Raises:
        ValueError: not exactly one world, an agent given (the bags are the observed robot),
            or no usable bag.
    """
    from gr_drl_ros.core.td3 import load_policy
    from gr_drl_ros.evaluation.report import write_reports
    from gr_drl_ros.evaluation.trajectories import load_or_generate
    from gr_drl_ros.evaluation.tuning import TUNE_SEED0

    if len(options.worlds) != 1:
        raise ValueError("--bags: name the one map the bags were recorded on with --world")
    if options.agent or options.agent_model:
        raise ValueError("--bags: the bags are the observed robot; --agent and --agent-model do not apply")
    started = time.time()
    bags = find_bags(bag_paths)
    model, _ = _resolve_models(options)
    (key, world), = load_worlds(options).items()
    ts, record = bag_trajectories(bags, world, load_policy(model).spec)
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)
    trials_path = out / "bag_trials.npz"
    ts.save(trials_path)
    fixed = dict(options.fixed_temperatures)
    need = [r for r in options.recognizers if r not in fixed]
    workers = max(1, options.workers or os.cpu_count() or 1)
    with worker_pool(workers, options.ray) as pool:
        tuned, tune_path = {}, None
        if need and options.tune_trials > 0:  # fitted once on simulated drives of the world, as the sweep does
            with _bar(options, options.tune_trials, f"trajectories {key} (tune)", "trial") as bar:
                _, tune_path, _ = load_or_generate(world.config, world.goals, model, options.tune_trials,
                                                   Path(options.cache), TUNE_SEED0 + options.seed, options.max_steps,
                                                   workers, progress=bar.update, pool=pool)
            tuned = tune_temperatures(pool, [world_setup(key, world, str(tune_path), model, options, {})], need)
        temperatures = {r: fixed[r] if r in fixed else tuned[r]["temperature"]
                        for r in options.recognizers if r in fixed or r in tuned}
        setups = [world_setup(key, world, str(trials_path), model, options, temperatures)]
        results, curves = run_conditions(pool, setups, options.conditions, options.recognizers, options)
    navigation = {"events": {"goal": len(ts)}, "cache": display_path(trials_path), "from_cache": False,
                  "mean_duration_s": round(float(np.mean([ts.duration(i) for i in range(len(ts))])), 2)}
    trajectories = {key: WorldTrajectories(str(trials_path), None if tune_path is None else str(tune_path), navigation)}
    recognizers = {r: setups[0].describe(r) for r in options.recognizers}
    doc = sweep_document(replace(options, trials=len(ts)), {key: world}, trajectories, model, model, recognizers,
                         tuned, results, curves, started)
    doc["agent_model"] = {"bags": len(ts), "upper_bound": False}
    doc["bags"] = record
    (out / "sweep.json").write_text(json.dumps(doc, indent=1))
    write_reports(doc, out, options.plots, wrote=[out / "sweep.json"])
    print(f"{len(ts)} bags scored, {len(record['skipped'])} skipped; wall time {doc['wall_time_s']} s")
    return doc
