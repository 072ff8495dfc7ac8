"""Observed agents: what drives a trial of the offline evaluation towards its true goal.

An :class:`Agent` is a small, picklable description (it travels to the rollout workers) that
starts one :class:`Driver` per trial. The driver is asked for a command at every control step,
with the clean pose and laser scan, and remembers the command it sent last: the recogniser is
told that previous command as part of each observation. :mod:`gr_drl_ros.evaluation.trajectories`
rolls any agent out, records what an observer receives and caches it under the agent's
:meth:`Agent.identity`.

The one agent here is :class:`PolicyAgent`, the navigator policy driving exactly as
``navigator_node`` does (the paper's setting: the observer knows the observed agent's policy).
Another agent (a planner with a path follower, another policy) is a class with the same three
methods. No rclpy.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from sim_bridge.world_config import Goal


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

    def drive(self, world, goal: Goal) -> Driver:
        """A driver for one trial in ``world`` (a :class:`sim_bridge.world.World`, already reset
        for the trial) to ``goal``."""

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

    def drive(self, world, goal: Goal) -> Driver:
        from gr_drl_ros.core.navigator import NavGoal, Navigator

        return Navigator(load_cached_policy(self.model), world.cfg.goal_tolerance, NavGoal(goal.name, goal.x, goal.y))

    def identity(self) -> dict:
        return {"model": file_digest(self.model)}

    def describe(self) -> dict:
        return {"model": self.model, "model_sha256": file_digest(self.model)}
