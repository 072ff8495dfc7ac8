"""Trajectories of the observed agent for offline evaluation: roll the navigator policy out in
the :class:`sim_bridge.world.World` (no ROS graph), or any other observed agent of
:mod:`gr_drl_ros.evaluation.agents`, record what an observer would receive,
and cache the result so every evaluation condition reuses the same trials.

Trial ``i`` of a set is fully determined by ``seed0 + i``: the world is reseeded with it,
the start is drawn from the world's start region and the true goal is taken from a
balanced, seeded shuffle of the goal set (each goal equally often, up to rounding). The
default agent, the navigator policy, acts exactly as ``navigator_node`` does: the actor on the
state built from the clean scan, pose and previous command for the true goal. A trial ends at the goal
(distance < ``goal_tolerance``), on a collision, or at ``max_steps``.

Per step ``k`` (time ``k * dt`` from the trial's start) we store the observation the agent
acted on: pose (x, y, yaw), the raw laser ranges (inf = no return), the previous command
(v, omega) and the command it sent (SI units), plus the positions of moving obstacles (for
plots). Steps of all trials are concatenated; ``offsets[i]:offsets[i+1]`` are trial i's.
The cache is a compressed ``.npz`` keyed by the world file, the goal set, the agent (for the
navigator policy: the model file's contents), the trial count, seeds and step cap. Rollouts use every core through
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

from gr_drl_ros.evaluation.drivers import EVENTS, Agent, PolicyAgent, file_digest, rollout
from sim_bridge.world_config import Goal, WorldConfig

log = logging.getLogger(__name__)

CACHE_VERSION = 2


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

_WORLDS: dict = {}


def init_worker(threads: int = 1) -> None:
    """Pool initialiser: one torch thread per process (the processes fill the cores)."""
    import torch

    torch.set_num_threads(threads)


def each_result(fn: Callable, jobs: Sequence, workers: int = 1, pool=None, chunksize: int = 1):
    """``fn`` over ``jobs``, results in the order they finish: on ``pool`` when given, else in
    this process (``workers`` 1) or on that many spawned processes (torch and pybullet are not
    fork-friendly; :func:`init_worker`), closed when the iteration ends."""
    if pool is not None:
        yield from pool.imap_unordered(fn, jobs, chunksize=chunksize)
        return
    if workers <= 1:
        yield from map(fn, jobs)
        return
    own = mp.get_context("spawn").Pool(workers, initializer=init_worker)
    try:
        yield from own.imap_unordered(fn, jobs, chunksize=chunksize)
    finally:
        own.close()
        own.join()


def _world(cfg: WorldConfig):
    from sim_bridge.world import World

    key = (cfg.name, cfg.source, repr(cfg))
    if key not in _WORLDS:
        _WORLDS[key] = World(cfg, seed=0)
    return _WORLDS[key]


def as_agent(agent: Agent | str | os.PathLike) -> Agent:
    """An agent as given, or the :class:`PolicyAgent` of a checkpoint path."""
    return PolicyAgent(str(agent)) if isinstance(agent, (str, os.PathLike)) else agent


@dataclass(frozen=True)
class RolloutJob:
    """One trial for a rollout worker."""

    world: WorldConfig
    agent: Agent
    index: int  #: the trial's index in its set
    goal: Goal  #: its true goal
    seed: int
    max_steps: int


def _rollout_job(job: RolloutJob) -> tuple[int, dict]:
    return job.index, rollout(_world(job.world), job.agent, job.goal, job.seed, job.max_steps)


def cache_key(world_cfg: WorldConfig, goals: Sequence[Goal], agent: Agent | str, n_trials: int,
              seed0: int, max_steps: int) -> str:
    """A short hash of everything a trajectory set depends on (``agent``: an agent or a checkpoint path)."""
    src = world_cfg.source
    world_digest = file_digest(src) if os.path.isfile(src) else repr(world_cfg)
    blob = json.dumps({"v": CACHE_VERSION, "world": world_digest, "name": world_cfg.name,
                       "goals": [(g.name, g.x, g.y) for g in goals], **as_agent(agent).identity(),
                       "n": n_trials, "seed0": seed0, "max_steps": max_steps}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def generate(world_cfg: WorldConfig, goals: Sequence[Goal], agent: Agent | str, n_trials: int,
             seed0: int = 0, max_steps: int = 500, workers: Optional[int] = None,
             progress: Optional[Callable[[int], None]] = None, pool=None) -> TrajectorySet:
    """Roll out ``n_trials`` trials (see the module docstring).

    Args:
        world_cfg: the world.
        goals: the candidate goals; the true goal of each trial is one of them.
        agent: the observed agent (:mod:`gr_drl_ros.evaluation.agents`), or the checkpoint of
            the navigator policy that drives (a :class:`PolicyAgent`).
        n_trials: number of trials.
        seed0: trial i uses seed ``seed0 + i``.
        max_steps: step cap per trial.
        workers: processes (default: every core); 1 runs in this process.
        progress: called with 1 after each finished trial.
        pool: a ``multiprocessing`` pool to use (initialised with :func:`init_worker`)
            instead of starting one.
    """
    if n_trials < 1:
        raise ValueError(f"n_trials must be >= 1, got {n_trials}")
    if not goals:
        raise ValueError("the goal set is empty")
    goals = list(goals)
    agent = as_agent(agent)
    true_goals = balanced_goals(n_trials, len(goals), seed0)
    jobs = [RolloutJob(world_cfg, agent, i, goals[int(true_goals[i])], seed0 + i, max_steps) for i in range(n_trials)]
    workers = max(1, min(workers or os.cpu_count() or 1, n_trials))
    results: dict[int, dict] = {}
    for i, r in each_result(_rollout_job, jobs, workers, pool):
        results[i] = r
        if progress:
            progress(1)
    rollouts = [results[i] for i in range(n_trials)]
    lengths = np.array([len(r["pose"]) for r in rollouts])
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    t = np.concatenate([np.arange(n) * world_cfg.dt for n in lengths])
    meta = {**agent.describe(), "world_source": world_cfg.source, "n_trials": n_trials, "seed0": seed0,
            "max_steps": max_steps, "cache_version": CACHE_VERSION}
    return TrajectorySet(
        world=world_cfg.name, goal_names=[g.name for g in goals],
        goals=np.array([(g.x, g.y) for g in goals], dtype=float), dt=world_cfg.dt,
        seeds=np.arange(seed0, seed0 + n_trials), true_goal=true_goals,
        event=np.array([r["event"] for r in rollouts], dtype=int), offsets=offsets, t=t,
        pose=np.concatenate([r["pose"] for r in rollouts]), ranges=np.concatenate([r["ranges"] for r in rollouts]),
        prev_cmd=np.concatenate([r["prev_cmd"] for r in rollouts]), cmd=np.concatenate([r["cmd"] for r in rollouts]),
        moving=np.concatenate([r["moving"] for r in rollouts]), meta=meta)


def load_or_generate(world_cfg: WorldConfig, goals: Sequence[Goal], agent: Agent | str, n_trials: int,
                     cache_dir: Path, seed0: int = 0, max_steps: int = 500,
                     workers: Optional[int] = None,
                     progress: Optional[Callable[[int], None]] = None,
                     pool=None) -> tuple[TrajectorySet, Path, bool]:
    """The cached set for these inputs, generating (and caching) it when missing.

    Returns:
        (trajectories, cache path, whether it came from the cache).
    """
    key = cache_key(world_cfg, goals, agent, n_trials, seed0, max_steps)
    path = Path(cache_dir) / f"traj_{world_cfg.name}_{n_trials}_{key}.npz"
    if path.is_file():
        try:
            return TrajectorySet.load(path), path, True
        except (OSError, ValueError, KeyError) as e:
            log.warning("trajectory cache %s unreadable (%s); regenerating", path, e)
    ts = generate(world_cfg, goals, agent, n_trials, seed0, max_steps, workers, progress, pool)
    ts.save(path)
    return ts, path, False
