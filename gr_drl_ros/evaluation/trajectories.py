"""Trajectories of the observed agent for offline evaluation: roll the navigator policy out in
the :class:`sim_bridge.world.World` (no ROS graph), record what an observer would receive,
and cache the result so every evaluation condition reuses the same trials.

Trial ``i`` of a set is fully determined by ``seed0 + i``: the world is reseeded with it,
the start is drawn from the world's start region and the true goal is taken from a
balanced, seeded shuffle of the goal set (each goal equally often, up to rounding). The
navigator acts exactly as ``navigator_node`` does: the actor on the state built from the
clean scan, pose and previous command for the true goal. A trial ends at the goal
(distance < ``goal_tolerance``), on a collision, or at ``max_steps``.

Per step ``k`` (time ``k * dt`` from the trial's start) we store the observation the agent
acted on: pose (x, y, yaw), the raw laser ranges (inf = no return), the previous command
(v, omega) and the command it sent (SI units), plus the positions of moving obstacles (for
plots). Steps of all trials are concatenated; ``offsets[i]:offsets[i+1]`` are trial i's.
The cache is a compressed ``.npz`` keyed by the world file, the goal set, the model file's
contents, the trial count, seeds and step cap (and the agent spec when another agent of
:mod:`gr_drl_ros.evaluation.agents` drives instead of the navigator: ``agent="planner"``). Rollouts use every core through
:mod:`multiprocessing`. No rclpy.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing as mp
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from sim_bridge.world_config import Goal, WorldConfig

log = logging.getLogger(__name__)

CACHE_VERSION = 2
EVENTS = ("running", "goal", "collision", "timeout")


@dataclass
class TrajectorySet:
    """Recorded trials of one world and goal set (see the module docstring for the layout)."""

    world: str  #: world name
    goal_names: list
    goals: np.ndarray  #: (G, 2)
    dt: float
    seeds: np.ndarray  #: (N,)
    true_goal: np.ndarray  #: (N,) goal index
    event: np.ndarray  #: (N,) index into EVENTS of how the trial ended
    offsets: np.ndarray  #: (N + 1,)
    t: np.ndarray  #: (S,) seconds since the trial began
    pose: np.ndarray  #: (S, 3)
    ranges: np.ndarray  #: (S, beams) float32
    prev_cmd: np.ndarray  #: (S, 2)
    cmd: np.ndarray  #: (S, 2)
    moving: np.ndarray  #: (S, M, 2), NaN-padded
    meta: dict

    def __len__(self) -> int:
        return int(self.seeds.size)

    def trial(self, i: int) -> dict:
        """Arrays of trial i: ``t``, ``pose``, ``ranges``, ``prev_cmd``, ``cmd``, ``moving``,
        plus ``true_goal``, ``event`` (a name), ``seed`` and ``duration`` (seconds)."""
        a, b = int(self.offsets[i]), int(self.offsets[i + 1])
        return {"t": self.t[a:b], "pose": self.pose[a:b], "ranges": self.ranges[a:b],
                "prev_cmd": self.prev_cmd[a:b], "cmd": self.cmd[a:b], "moving": self.moving[a:b],
                "true_goal": int(self.true_goal[i]), "event": EVENTS[int(self.event[i])],
                "seed": int(self.seeds[i]), "duration": self.duration(i)}

    def duration(self, i: int) -> float:
        """The trial's duration: the number of steps times dt."""
        return float((self.offsets[i + 1] - self.offsets[i]) * self.dt)

    def event_counts(self) -> dict:
        return {name: int(np.sum(self.event == k)) for k, name in enumerate(EVENTS) if k}

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(
            tmp, goals=self.goals, dt=self.dt, seeds=self.seeds, true_goal=self.true_goal,
            event=self.event, offsets=self.offsets, t=self.t, pose=self.pose, ranges=self.ranges,
            prev_cmd=self.prev_cmd, cmd=self.cmd, moving=self.moving,
            meta=json.dumps({**self.meta, "world": self.world, "goal_names": list(self.goal_names)}))
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> "TrajectorySet":
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            return cls(world=meta["world"], goal_names=meta["goal_names"], goals=z["goals"],
                       dt=float(z["dt"]), seeds=z["seeds"], true_goal=z["true_goal"], event=z["event"],
                       offsets=z["offsets"], t=z["t"], pose=z["pose"], ranges=z["ranges"],
                       prev_cmd=z["prev_cmd"], cmd=z["cmd"], moving=z["moving"], meta=meta)


def balanced_goals(n_trials: int, n_goals: int, seed: int) -> np.ndarray:
    """True goal indices: each goal ``n_trials / n_goals`` times (the remainder drawn), shuffled."""
    rng = np.random.default_rng(seed)
    base = np.tile(np.arange(n_goals), n_trials // n_goals)
    rest = rng.choice(n_goals, n_trials - base.size, replace=False) if n_trials % n_goals else []
    out = np.concatenate([base, np.asarray(rest, dtype=int)]).astype(int)
    rng.shuffle(out)
    return out


# ---- rollouts (one worker per core) ---------------------------------------------------------

_W: dict = {}


def init_worker(threads: int = 1) -> None:
    """Pool initialiser: one torch thread per process (the processes fill the cores)."""
    import torch

    torch.set_num_threads(threads)


def _policy(model_path: str):
    from gr_drl_ros.core.td3 import load_policy

    key = ("policy", model_path)
    if key not in _W:
        _W[key] = load_policy(model_path)
    return _W[key]


def _world(cfg: WorldConfig):
    from sim_bridge.world import World

    key = ("world", cfg.name, cfg.source, repr(cfg))
    if key not in _W:
        _W[key] = World(cfg, seed=0)
    return _W[key]


def rollout(world, policy, goal: Goal, seed: int, max_steps: int) -> dict:
    """Drive one trial with the navigator core (:class:`gr_drl_ros.core.navigator.Navigator`, the
    deterministic actor, as ``navigator_node`` drives) and record it.

    Args:
        world: a :class:`sim_bridge.world.World` (reset here).
        policy: a :class:`gr_drl_ros.core.td3.Policy`.
        goal: the true goal.
        seed: reseeds the world (start position, moving obstacles).
        max_steps: step cap.
    Returns:
        ``pose``, ``ranges``, ``prev_cmd``, ``cmd``, ``moving`` arrays (one row per control
        step, the final zero command at the goal excluded) and ``event`` (an index into
        :data:`EVENTS`).
    """
    from gr_drl_ros.core.navigator import Navigator, NavGoal

    cfg = world.cfg
    world.reset(goal=goal, seed=seed)
    nav = Navigator(policy, cfg.goal_tolerance, NavGoal(goal.name, goal.x, goal.y))
    M = cfg.moving.count
    poses, scans, prevs, cmds, moving = [], [], [], [], []
    event = 3
    for _ in range(max_steps):
        scan = world.scan()
        pose = world.pose
        prev = nav.prev_cmd
        cmd = nav.step(pose, scan)
        if cmd.reached:
            event = 1
            break
        mv = np.full((M, 2), np.nan)
        mv[:len(world.moving_xy)] = world.moving_xy
        poses.append(pose), scans.append(scan.astype(np.float32)), prevs.append(prev)
        cmds.append((cmd.v, cmd.omega)), moving.append(mv)
        if world.step(cmd.v, cmd.omega).collided:
            event = 2
            break
    return {"pose": np.asarray(poses).reshape(-1, 3), "ranges": np.asarray(scans).reshape(len(poses), -1),
            "prev_cmd": np.asarray(prevs).reshape(-1, 2), "cmd": np.asarray(cmds).reshape(-1, 2),
            "moving": np.asarray(moving, dtype=float).reshape(len(poses), M, 2), "event": event}


def _agent(spec: str, model_path: str):
    from gr_drl_ros.evaluation.agents import make_agent

    key = ("agent", spec, model_path)
    if key not in _W:
        _W[key] = make_agent(spec, model_path)
    return _W[key]


def _rollout_job(job: tuple) -> tuple[int, dict]:
    cfg, model_path, i, goal, seed, max_steps, agent = job
    if agent is None:
        return i, rollout(_world(cfg), _policy(model_path), goal, seed, max_steps)
    from gr_drl_ros.evaluation.agents import run_trial

    return i, run_trial(_agent(agent, model_path), _world(cfg), goal, seed, max_steps)


def _file_digest(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def cache_key(world_cfg: WorldConfig, goals: Sequence[Goal], model_path: str, n_trials: int,
              seed0: int, max_steps: int, agent: Optional[str] = None) -> str:
    """A short hash of everything a trajectory set depends on."""
    src = world_cfg.source
    world_digest = _file_digest(src) if os.path.isfile(src) else repr(world_cfg)
    d = {"v": CACHE_VERSION, "world": world_digest, "name": world_cfg.name,
         "goals": [(g.name, g.x, g.y) for g in goals], "model": _file_digest(model_path),
         "n": n_trials, "seed0": seed0, "max_steps": max_steps}
    if agent is not None:  # the navigator's sets keep the keys they had
        from gr_drl_ros.evaluation.agents import parse_agent_spec

        spec = parse_agent_spec(agent, str(model_path))
        d["agent"] = [spec.kind, repr(spec.params)]
        if spec.kind in ("self", "td3"):
            d["agent_model"] = _file_digest(_resolve_model(spec.params.path))
    blob = json.dumps(d, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _resolve_model(path: str) -> str:
    from gr_drl_ros.paths import resolve

    return str(resolve(path))


def generate(world_cfg: WorldConfig, goals: Sequence[Goal], model_path: str, n_trials: int,
             seed0: int = 0, max_steps: int = 500, workers: Optional[int] = None,
             progress: Optional[Callable[[int], None]] = None, pool=None,
             agent: Optional[str] = None) -> TrajectorySet:
    """Roll out ``n_trials`` trials (see the module docstring).

    Args:
        world_cfg: the world.
        goals: the candidate goals; the true goal of each trial is one of them.
        model_path: the navigator's checkpoint.
        n_trials: number of trials.
        seed0: trial i uses seed ``seed0 + i``.
        max_steps: step cap per trial.
        workers: processes (default: every core); 1 runs in this process.
        progress: called with 1 after each finished trial.
        pool: a ``multiprocessing`` pool to use (initialised with :func:`init_worker`)
            instead of starting one.
        agent: an agent spec of :mod:`gr_drl_ros.evaluation.agents` (``"planner"``,
            ``"td3:PATH"``, ...) that drives instead of the navigator; ``"self"`` is the
            navigator with ``model_path``. None: the navigator (:func:`rollout`).
    """
    if n_trials < 1:
        raise ValueError(f"n_trials must be >= 1, got {n_trials}")
    if not goals:
        raise ValueError("the goal set is empty")
    goals = list(goals)
    if agent is not None:
        from gr_drl_ros.evaluation.agents import parse_agent_spec

        parse_agent_spec(agent, str(model_path))  # a bad spec fails here, not in a worker
    idx = balanced_goals(n_trials, len(goals), seed0)
    jobs = [(world_cfg, str(model_path), i, goals[int(idx[i])], seed0 + i, max_steps, agent)
            for i in range(n_trials)]
    workers = max(1, min(workers or os.cpu_count() or 1, n_trials))
    results: dict[int, dict] = {}
    if pool is not None:
        it = pool.imap_unordered(_rollout_job, jobs, chunksize=1)
    elif workers == 1:
        it = map(_rollout_job, jobs)
    else:
        # spawn: torch and pybullet are not fork-friendly
        own = mp.get_context("spawn").Pool(workers, initializer=init_worker)
        it = own.imap_unordered(_rollout_job, jobs, chunksize=1)
    try:
        for i, r in it:
            results[i] = r
            if progress:
                progress(1)
    finally:
        if pool is None and workers > 1:
            own.close()
            own.join()
    rs = [results[i] for i in range(n_trials)]
    lengths = np.array([len(r["pose"]) for r in rs])
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    t = np.concatenate([np.arange(n) * world_cfg.dt for n in lengths])
    meta = {"model": str(model_path), "model_sha256": _file_digest(model_path),
            "world_source": world_cfg.source, "n_trials": n_trials, "seed0": seed0,
            "max_steps": max_steps, "cache_version": CACHE_VERSION}
    if agent is not None:
        meta["agent"] = agent
    return TrajectorySet(
        world=world_cfg.name, goal_names=[g.name for g in goals],
        goals=np.array([(g.x, g.y) for g in goals], dtype=float), dt=world_cfg.dt,
        seeds=np.arange(seed0, seed0 + n_trials), true_goal=idx,
        event=np.array([r["event"] for r in rs], dtype=int), offsets=offsets, t=t,
        pose=np.concatenate([r["pose"] for r in rs]), ranges=np.concatenate([r["ranges"] for r in rs]),
        prev_cmd=np.concatenate([r["prev_cmd"] for r in rs]), cmd=np.concatenate([r["cmd"] for r in rs]),
        moving=np.concatenate([r["moving"] for r in rs]), meta=meta)


def load_or_generate(world_cfg: WorldConfig, goals: Sequence[Goal], model_path: str, n_trials: int,
                     cache_dir: Path, seed0: int = 0, max_steps: int = 500,
                     workers: Optional[int] = None,
                     progress: Optional[Callable[[int], None]] = None,
                     pool=None, agent: Optional[str] = None) -> tuple[TrajectorySet, Path, bool]:
    """The cached set for these inputs, generating (and caching) it when missing (``agent``:
    see :func:`generate`).

    Returns:
        (trajectories, cache path, whether it came from the cache).
    """
    key = cache_key(world_cfg, goals, model_path, n_trials, seed0, max_steps, agent)
    tag = "" if agent is None else "_" + "".join(c if c.isalnum() else "-" for c in agent.split(":")[0])
    path = Path(cache_dir) / f"traj_{world_cfg.name}{tag}_{n_trials}_{key}.npz"
    if path.is_file():
        try:
            return TrajectorySet.load(path), path, True
        except (OSError, ValueError, KeyError) as e:
            log.warning("trajectory cache %s unreadable (%s); regenerating", path, e)
    ts = generate(world_cfg, goals, model_path, n_trials, seed0, max_steps, workers, progress, pool, agent)
    ts.save(path)
    return ts, path, False
