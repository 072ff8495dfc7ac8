"""What drives a trial of the offline evaluation towards its true goal, and the one loop that
rolls a trial out.

An :class:`Agent` is a small, picklable description (it travels to the rollout workers) that
starts one :class:`Driver` per trial. The driver is asked for a command at every control step,
with the clean pose and laser scan, and remembers the command it sent last: the recogniser is
told that previous command as part of each observation. :mod:`gr_drl_ros.evaluation.trajectories`
rolls any agent out, records what an observer receives and caches it under the agent's
:meth:`Agent.identity`.

:class:`PolicyAgent` is the navigator policy of a checkpoint driving exactly as
``navigator_node`` does; :class:`gr_drl_ros.evaluation.agents.ZooAgent` is any robot of the
agent zoo (a planner with a path follower, a local planner, a person with a joystick, another
policy) behind the same three methods. :func:`rollout` drives one trial with any of them. No
rclpy.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from typing import Optional, Protocol, Sequence

import numpy as np

from sim_bridge.world_config import Goal

#: how a trial ended (the codes a trajectory set stores)
EVENTS = ("running", "goal", "collision", "timeout")


class Command(Protocol):
    """One control step's decision (:class:`gr_drl_ros.core.navigator.NavCommand` is one)."""

    v: float  #: forward speed, m/s
    omega: float  #: turn rate, rad/s
    reached: bool  #: the goal is reached; the trial ends without sending this command


class Driver(Protocol):
    """One drive of an agent to one goal (:class:`gr_drl_ros.core.navigator.Navigator` is one)."""

    prev_cmd: tuple[float, float]  #: the command (v, omega) sent at the previous step, zero at first

    def step(self, pose: Sequence[float], ranges: np.ndarray) -> Command:
        """The command for this observation: pose (x, y, yaw) and raw laser ranges."""


class Agent(Protocol):
    """An observed agent, as the rollout workers get it."""

    def drive(self, world, goal: Goal, seed: int) -> Driver:
        """A driver for one trial in ``world`` (a :class:`sim_bridge.world.World`, already reset
        for the trial with ``seed``) to ``goal``."""

    def identity(self) -> dict:
        """What the agent's trajectories depend on, JSON-serialisable: part of the cache key."""

    def describe(self) -> dict:
        """What the trajectory set records about the agent (its ``meta``)."""


def file_digest(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's contents, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


_POLICIES: dict = {}


def load_cached_policy(model_path: str):
    """The policy of a checkpoint, loaded once per process."""
    from gr_drl_ros.core.td3 import load_policy

    if model_path not in _POLICIES:
        _POLICIES[model_path] = load_policy(model_path)
    return _POLICIES[model_path]


@dataclass(frozen=True)
class PolicyAgent:
    """The navigator policy of a checkpoint, driving with the deterministic actor as
    ``navigator_node`` does (:class:`gr_drl_ros.core.navigator.Navigator`)."""

    model: str  #: the checkpoint's path

    def drive(self, world, goal: Goal, seed: int) -> Driver:
        from gr_drl_ros.core.navigator import NavGoal, Navigator

        return Navigator(load_cached_policy(self.model), world.cfg.goal_tolerance, NavGoal(goal.name, goal.x, goal.y))

    def identity(self) -> dict:
        return {"model": file_digest(self.model)}

    def describe(self) -> dict:
        return {"model": self.model, "model_sha256": file_digest(self.model)}


def rollout(world, agent: Agent, goal: Optional[Goal], seed: int, max_steps: int) -> dict:
    """Drive one trial with an agent and record it.

    Args:
        world: a :class:`sim_bridge.world.World` (reset here).
        agent: the observed agent .
        goal: the true goal; None: the world draws one (a training world's random goal).
        seed: reseeds the world (start position, moving obstacles).
        max_steps: step cap.
    Returns:
        ``pose``, ``ranges``, ``prev_cmd``, ``cmd``, ``moving`` arrays (one row per control
        step, the final zero command at the goal excluded) and ``event`` (an index into
        :data:`EVENTS`).
    """
    cfg = world.cfg
    world.reset(goal=goal, seed=seed)
    goal = world.goal
    driver = agent.drive(world, goal, seed)
    n_moving = cfg.moving.count
    poses, scans, prevs, cmds, moving = [], [], [], [], []
    event = EVENTS.index("timeout")
    for _ in range(max_steps):
        scan = world.scan()
        pose = world.pose
        prev = driver.prev_cmd
        cmd = driver.step(pose, scan)
        if cmd.reached:
            event = EVENTS.index("goal")
            break
        obstacles = np.full((n_moving, 2), np.nan)
        obstacles[:len(world.moving_xy)] = world.moving_xy
        poses.append(pose), scans.append(scan.astype(np.float32)), prevs.append(prev)
        cmds.append((cmd.v, cmd.omega)), moving.append(obstacles)
        if world.step(cmd.v, cmd.omega).collided:
            event = EVENTS.index("collision")
            break
    return {"pose": np.asarray(poses).reshape(-1, 3), "ranges": np.asarray(scans).reshape(len(poses), -1),
            "prev_cmd": np.asarray(prevs).reshape(-1, 2), "cmd": np.asarray(cmds).reshape(-1, 2),
            "moving": np.asarray(moving, dtype=float).reshape(len(poses), n_moving, 2), "event": event}
