"""``benchmark recognizer``: in-process latency of one recogniser update, and offline throughput.

- ``Recognizer.update(obs)`` (state rebuild for every goal, one batched critic/actor pass,
  running scores, posterior) for 5 and 100 goals and each measure: p50/p99/max in ms, with
  torch on one thread as the node runs it. Targets: p99 <= 1 ms (5 goals), <= 5 ms (100).
  The scans are clean (rays to the walls of a 10 m room), so the default laser denoising only
  checks them; one more case, ``likelihood`` with 0.5 m of laser noise, times the median too.
- The cost-based baseline beside them (``CostRecognizer.update(pose)`` with fast-marching path
  costs on the static test map, its fitted temperature; the distance fields are built once per
  goal set, before timing, as a node would on receiving the goals and the map), 5 and 100
  goals in free cells.
- The offline path (``score_batch`` + ``posteriors_from_scores`` over 300-step trajectories,
  5 goals): observations per second, clean scans, and noisy ones for ``likelihood``.

- With ``--accuracy N``: N actor drives on the static test map (``gr_drl_ros.evaluation.trajectories``,
  seeds 0..N-1, balanced true goals), clean and fully observed; the fraction whose final
  argmax is the true goal, per measure and critic head. (Not a speed figure, but the one that
  chose the defaults; the evaluator's tables are the full picture.)

- The default prepared ahead: ``Recognizer.prepare`` with each step's pose, scan and previous
  command before its update, as ``recognizer_node`` does when odometry and scan are in; only
  the update, which then has the command's part left, is timed.
- ``--idle-ms MS``: a pause of MS before every timed update, as between the steps of a control
  loop (a 10 Hz robot pauses about 100 ms); on a machine whose cores slow down or lose their
  caches while idle, the time that counts for a robot (few ``--updates`` then: each case
  takes updates x MS).

    benchmark recognizer [--model PATH] [--updates N] [--idle-ms MS] [--accuracy N] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gr_drl_ros import paths
from gr_drl_ros.core.recognizer import (MEASURES, Observation, Recognizer, RecognizerConfig,
                                   delivered_step_scores, goal_distances, held, posteriors_from_scores,
                                   score_batch)
from gr_drl_ros.core.td3 import ModelLoadError, load_policy


#: per-beam laser noise (m) of the noisy cases: far above the denoiser's 0.05 m threshold
NOISY_SCAN_M = 0.5


def room_scan(pose, beams: int, range_max: float = 7.0, half: float = 5.0, noise_m: float = 0.0,
              rng=None) -> np.ndarray:
    """A clean scan from ``pose`` inside a square room of side 2 ``half`` (180-degree laser),
    no return (inf) beyond ``range_max``; ``noise_m`` adds Gaussian noise to the returns."""
    x, y, yaw = pose
    a = yaw + np.linspace(-np.pi / 2, np.pi / 2, beams)
    with np.errstate(divide="ignore"):
        tx = (np.where(np.cos(a) > 0, half, -half) - x) / np.cos(a)
        ty = (np.where(np.sin(a) > 0, half, -half) - y) / np.sin(a)
    r = np.minimum(np.where(tx > 0, tx, np.inf), np.where(ty > 0, ty, np.inf))
    if noise_m:
        r = np.maximum(r + rng.normal(0.0, noise_m, beams), 0.0)
    return np.where(r <= range_max, r, np.inf)


def _observations(n: int, beams: int, seed: int = 0, noise_m: float = 0.0) -> list[Observation]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        pose = (float(rng.uniform(-4, 4)), float(rng.uniform(-4, 4)), float(rng.uniform(-3, 3)))
        ranges = room_scan(pose, beams, noise_m=noise_m, rng=rng)
        out.append(Observation(0.1 * k, pose, ranges,
                               (float(rng.uniform(0, 0.5)), float(rng.uniform(-1, 1))),
                               (float(rng.uniform(0, 0.5)), float(rng.uniform(-1, 1)))))
    return out


def _own_actor_commands(policy, obs: list[Observation], goal) -> list[Observation]:
    """The observations with the command the actor gives for ``goal`` at each: a robot that
    drives with the model's own actor, for which the own-actor check stays undecided."""
    import torch

    from gr_drl_ros.core.state import action_to_cmd, build_state

    out = []
    for o in obs:
        s = build_state(np.asarray(o.ranges), np.asarray(o.pose), np.asarray(o.prev_cmd), goal, policy.spec)
        with torch.inference_mode():
            a = policy.actor(torch.from_numpy(s[None])).numpy()[0].astype(np.float64)
        out.append(Observation(o.t, o.pose, o.ranges, o.prev_cmd, tuple(action_to_cmd(a, policy.spec))))
    return out


def update_latency(policy, n_goals: int, measure: str, updates: int, noise_m: float = 0.0,
                   own_actor: bool = False, small_batch: bool = True, idle_s: float = 0.0,
                   prepared: bool = False) -> dict:
    """Latency figures (ms) of ``updates`` calls of ``Recognizer.update``; with ``own_actor``
    the commands are the model's own actor's, so the own-actor check runs the actor at every
    update (for any other robot it stops after the first updates). ``small_batch`` False: the
    networks run through torch, as before :mod:`gr_drl_ros.core.small_batch` (for the ratio).
    ``idle_s``: a pause before every timed update; ``prepared``: ``Recognizer.prepare`` of each
    step's state before it (and before the pause), untimed."""
    rng = np.random.default_rng(1)
    goals = rng.uniform(-4.5, 4.5, (n_goals, 2))
    rec = Recognizer(policy, goals, RecognizerConfig(measure=measure))
    if not small_batch:
        rec._nets = None
    obs = _observations(updates + 50, policy.spec.beams, noise_m=noise_m)
    if own_actor:
        obs = _own_actor_commands(policy, obs, goals[0])
    for o in obs[:50]:
        rec.update(o)
    times = np.empty(updates)
    for i, o in enumerate(obs[50:]):
        if prepared and not rec.prepare(o.pose, o.ranges, o.prev_cmd):
            raise RuntimeError(f"measure {measure}: nothing to prepare")
        if idle_s:
            time.sleep(idle_s)
        t0 = time.perf_counter()
        rec.update(o)
        times[i] = time.perf_counter() - t0
    if own_actor and rec.own_actor_probability < 0.5:
        raise RuntimeError("the own-actor drive was not taken for the own actor")
    # a held observation (a command below hold_below) is not scored, so it uses nothing prepared
    scored = updates - int(held(np.array([o.cmd for o in obs[50:]]), rec.cfg.hold_below).sum()) \
        if rec.cfg.hold_below else updates
    if prepared and rec.prepared_updates < scored:
        raise RuntimeError(f"{scored - rec.prepared_updates} prepared updates did not use what was prepared")
    return {**_latency_row(times, n_goals, measure, noise_m), "own_actor": own_actor,
            "small_batch": rec._nets is not None, "idle_ms": idle_s * 1e3, "prepared": prepared}


def _latency_row(times: np.ndarray, n_goals: int, measure: str, noise_m: float = 0.0) -> dict:
    """The ``recognizer_update`` figures of update times (s): p50 / p99 / max in ms."""
    ms = times * 1e3
    return {"benchmark": "recognizer_update", "goals": n_goals, "measure": measure, "updates": len(times),
            "scan_noise_m": noise_m,
            "p50_ms": round(float(np.percentile(ms, 50)), 4), "p99_ms": round(float(np.percentile(ms, 99)), 4),
            "max_ms": round(float(ms.max()), 4)}


def cost_update_latency(n_goals: int, updates: int, world: str = "test_map") -> dict:
    """Latency figures (ms) of ``updates`` calls of the fast-marching cost baseline's
    ``CostRecognizer.update``, goals drawn in free cells of ``world``."""
    from gr_drl_ros.core.baselines import CostConfig, CostRecognizer, OccupancyGrid
    from gr_drl_ros.evaluation.jobs import FITTED_TEMPERATURES
    from sim_bridge.world_config import load_world

    cfg = load_world(world)
    config = CostConfig(planner="fmm", temperature=FITTED_TEMPERATURES["cost_fmm"])
    grid = OccupancyGrid.from_world(cfg, config.resolution, config.inflation)
    rng = np.random.default_rng(1)
    free = [(x, y) for x, y in rng.uniform(-4.5, 4.5, (40 * n_goals, 2)) if not grid.occ[grid.cell(x, y)]]
    rec = CostRecognizer(cfg, np.array(free[:n_goals]), config)
    rec.reset()
    poses = [(float(x), float(y), 0.0) for x, y in free[n_goals:]]
    times = np.empty(updates)
    for i in range(updates + 50):
        t0 = time.perf_counter()
        rec.update(poses[i % len(poses)])
        if i >= 50:
            times[i - 50] = time.perf_counter() - t0
    return _latency_row(times, n_goals, "cost_fmm")


def offline_throughput(policy, measure: str, trajectories: int = 20, steps: int = 300, n_goals: int = 5,
                       noise_m: float = 0.0) -> dict:
    """Observations per second of the batched offline path."""
    rng = np.random.default_rng(2)
    goals = rng.uniform(-4.5, 4.5, (n_goals, 2))
    beams = policy.spec.beams
    data = []
    for _ in range(trajectories):
        poses = np.c_[rng.uniform(-4, 4, (steps, 2)), rng.uniform(-3, 3, steps)]
        ranges = np.stack([room_scan(p, beams, noise_m=noise_m, rng=rng) for p in poses])
        cmds = np.c_[rng.uniform(0, 0.5, steps), rng.uniform(-1, 1, steps)]
        prev = np.r_[[[0.0, 0.0]], cmds[:-1]]
        data.append((ranges, poses, prev, cmds))
    cfg = RecognizerConfig(measure=measure)
    ranges, poses, prev, cmds = data[0]  # once untimed: the first call imports what the path needs
    posteriors_from_scores(score_batch(policy, ranges, poses, prev, cmds, goals, measure), cfg, cmds=cmds,
                           distances=goal_distances(poses, goals))
    t0 = time.perf_counter()
    for ranges, poses, prev, cmds in data:
        s = score_batch(policy, ranges, poses, prev, cmds, goals, measure)
        posteriors_from_scores(s, cfg, cmds=cmds, distances=goal_distances(poses, goals))
    dt = time.perf_counter() - t0
    return {"benchmark": "recognizer_offline", "measure": measure, "goals": n_goals, "scan_noise_m": noise_m,
            "observations": trajectories * steps, "obs_per_s": round(trajectories * steps / dt)}


def drive_accuracy(policy, model_path: str, n_trials: int) -> list[dict]:
    """Final-argmax accuracy per measure and critic head over ``n_trials`` test-map drives."""
    from gr_drl_ros.evaluation.trajectories import generate
    from sim_bridge.world_config import load_world

    cfg = load_world("test_map")
    ts = generate(cfg, cfg.goals, model_path, n_trials, seed0=0, workers=1)
    out = []
    for measure in MEASURES:
        for head in ("min", "q1"):
            right = []
            for i in range(len(ts)):
                tr = ts.trial(i)
                s = score_batch(policy, tr["ranges"], tr["pose"], tr["prev_cmd"], tr["cmd"], ts.goals, measure,
                                critic_head=head)
                # (a progress measure's batch holds the action part and V: the step scores come from both)
                final = delivered_step_scores(s, RecognizerConfig(measure=measure, critic_head=head),
                                              cmds=tr["cmd"]).sum(0)
                right.append(int(np.argmax(final) == tr["true_goal"]))
            out.append({"benchmark": "recognizer_accuracy", "world": "test_map", "measure": measure,
                        "critic_head": head, "trials": len(ts), "final_top1": round(float(np.mean(right)), 3),
                        "reached": ts.event_counts().get("goal", 0)})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark recognizer", description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    ap.add_argument("--updates", type=int, default=2000, help="timed updates per case")
    ap.add_argument("--idle-ms", type=float, default=0.0, metavar="MS",
                    help="pause before every timed update (a control loop's idle time between steps; 0 = back to back)")
    ap.add_argument("--accuracy", type=int, default=0, metavar="N",
                    help="also the final-argmax accuracy over N test-map drives (0 = skip)")
    ap.add_argument("--json", action="store_true", help="one JSON line per result")
    args = ap.parse_args(argv)
    if not (np.isfinite(args.idle_ms) and 0.0 <= args.idle_ms <= 10_000.0):
        ap.error(f"--idle-ms {args.idle_ms:g} must be in [0, 10000]")
    if args.updates < 1:
        ap.error(f"--updates {args.updates} must be >= 1")
    import torch

    torch.set_num_threads(1)
    try:
        policy = load_policy(paths.resolve(args.model or paths.default_model()))
    except (FileNotFoundError, ModelLoadError) as e:
        print(f"benchmark recognizer: {e}")
        return 2
    idle = args.idle_ms / 1e3
    results = [update_latency(policy, g, m, args.updates, idle_s=idle) for g in (5, 100) for m in MEASURES]
    results.append(update_latency(policy, 5, "likelihood", args.updates, NOISY_SCAN_M, idle_s=idle))
    default = RecognizerConfig().measure
    results += [update_latency(policy, g, default, args.updates, prepared=True, idle_s=idle) for g in (5, 100)]
    results += [update_latency(policy, g, default, args.updates, own_actor=True, idle_s=idle) for g in (5, 100)]
    results += [update_latency(policy, g, default, args.updates, own_actor=own, small_batch=False, idle_s=idle)
                for g in (5, 100) for own in (False, True)]
    results += [cost_update_latency(g, args.updates) for g in (5, 100)]
    results += [offline_throughput(policy, m) for m in MEASURES]
    results.append(offline_throughput(policy, "likelihood", noise_m=NOISY_SCAN_M))
    if args.accuracy > 0:
        results += drive_accuracy(policy, policy.path, args.accuracy)
    for r in results:
        r["model"] = policy.path
        r["hidden"] = [policy.cfg.hidden1, policy.cfg.hidden2]
        if args.json:
            print(json.dumps(r))
        elif r["benchmark"] == "recognizer_update":
            target = 1.0 if r["goals"] == 5 else 5.0
            noisy = f", scans with {r['scan_noise_m']:g} m noise" if r["scan_noise_m"] else ""
            noisy += ", the robot drives with the own actor (the check runs the actor too)" if r.get("own_actor") else ""
            noisy += ", networks through torch (not the small-batch numpy passes)" if not r.get("small_batch", True) else ""
            noisy += ", its state part prepared ahead (only the rest timed)" if r.get("prepared") else ""
            noisy += f", {r['idle_ms']:g} ms idle before each" if r.get("idle_ms") else ""
            print(f"update {r['goals']:>3} goals {r['measure']:<10}  p50 {r['p50_ms']:.3f} ms  "
                  f"p99 {r['p99_ms']:.3f} ms  max {r['max_ms']:.3f} ms  (target p99 <= {target:g} ms){noisy}")
        elif r["benchmark"] == "recognizer_accuracy":
            print(f"accuracy {r['measure']:<10} critic {r['critic_head']:<3}  final top-1 {r['final_top1']:.3f} "
                  f"over {r['trials']} test-map drives ({r['reached']} reached the goal)")
        else:
            noisy = f", scans with {r['scan_noise_m']:g} m noise" if r["scan_noise_m"] else ""
            print(f"offline {r['goals']} goals {r['measure']:<10}  {r['obs_per_s']:,} observations/s "
                  f"({r['observations']} observations{noisy})")
    return 0
