"""The observed agent's brain: drive to a goal with the trained TD3 actor.

This is the pure core of ``navigator_node`` (and of any in-process rollout, such as the
offline evaluator's): given the robot pose, the laser ranges, the command sent last and a
goal, it builds the state exactly as :class:`gr_drl_ros.training.nav_env.NavEnv` does
(:func:`gr_drl_ros.core.state.build_state`), asks the actor for an action and maps it to a
command (v, omega) in SI units. It owns the goal-reached logic (distance below the
tolerance, sticky until a new goal is set) and the checks that a model fits the world it is
asked to drive in. No rclpy, no message types.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.core.state import StateSpec, action_to_cmd, build_state
from gr_drl_ros.core.td3 import ModelLoadError, Policy, load_policy

log = logging.getLogger(__name__)


class BadInput(ValueError):
    """An observation the navigator cannot act on; the message names the field and value."""


@dataclass(frozen=True)
class NavGoal:
    """A goal position with its name (a world goal id such as ``G3``, or ``""`` when the goal
    was given by coordinates that match no named goal)."""

    name: str
    x: float
    y: float

    def __post_init__(self):
        if not (math.isfinite(self.x) and math.isfinite(self.y)):
            raise ValueError(f"goal position must be finite, got ({self.x}, {self.y})")


@dataclass(frozen=True)
class NavCommand:
    """What the navigator decided for one observation."""

    v: float  #: forward speed, m/s
    omega: float  #: turn rate, rad/s
    reached: bool  #: the goal is reached (the command is zero)
    distance: float  #: distance to the goal, m


def spec_mismatches(model: StateSpec, world: StateSpec) -> list[str]:
    """Fields where a model's state spec disagrees with the robot and laser it would drive.

    Returns:
        Human-readable differences (``"beams: model 180, world 90"``); empty when they fit.
    """
    out = []
    for name in ("beams", "range_max", "v_max", "omega_max"):
        a, b = getattr(model, name), getattr(world, name)
        if not math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-9):
            out.append(f"{name}: model {a}, world {b}")
    return out


def load_for(path: str | Path, world_spec: Optional[StateSpec] = None) -> Policy:
    """Load a model and, when ``world_spec`` is given, check that it fits that robot and laser.

    Raises:
        ModelLoadError: missing, corrupt or mismatched model; the message names the file
            and every mismatching field.
    """
    policy = load_policy(path)
    if world_spec is not None:
        bad = spec_mismatches(policy.spec, world_spec)
        if bad:
            raise ModelLoadError(f"model file {path} does not fit this robot/laser ({'; '.join(bad)})")
    return policy


def validate_observation(pose: Sequence[float], ranges: np.ndarray, prev_cmd: Sequence[float],
                         spec: StateSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check an observation and return it as arrays.

    Raises:
        BadInput: a non-finite pose or previous command, or a scan whose length differs
            from the model's beam count.
    """
    p = np.asarray(pose, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise BadInput(f"pose must be 3 finite numbers (x, y, yaw), got {p.tolist()}")
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    if r.shape[0] != spec.beams:
        raise BadInput(f"scan has {r.shape[0]} ranges, the model expects {spec.beams}")
    if np.any(np.isnan(r)):
        raise BadInput(f"scan has {int(np.isnan(r).sum())} NaN ranges")
    c = np.asarray(prev_cmd, dtype=np.float64).reshape(-1)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise BadInput(f"previous command must be 2 finite numbers (v, omega), got {c.tolist()}")
    return p, r, c


def compute_command(policy: Policy, pose: Sequence[float], ranges: np.ndarray,
                    prev_cmd: Sequence[float], goal: NavGoal, tolerance: float) -> NavCommand:
    """One control step: the actor's command towards ``goal``, or zero inside the tolerance.

    Args:
        policy: a loaded model.
        pose: (x, y, yaw) of the robot.
        ranges: the laser ranges (``policy.spec.beams`` of them; ``inf`` = no return).
        prev_cmd: the command (v, omega) sent at the previous step.
        goal: where to go.
        tolerance: the goal counts as reached below this distance (m).

    Raises:
        BadInput: see :func:`validate_observation`.
    """
    spec = policy.spec
    p, r, c = validate_observation(pose, ranges, prev_cmd, spec)
    dist = math.hypot(goal.x - p[0], goal.y - p[1])
    if dist < tolerance:
        return NavCommand(0.0, 0.0, True, dist)
    state = build_state(r, p, c, (goal.x, goal.y), spec)
    v, omega = action_to_cmd(policy.act(state[None])[0], spec)
    return NavCommand(float(v), float(omega), False, dist)


class Navigator:
    """Drives to one goal at a time; remembers the command it sent and whether it arrived.

    Args:
        policy: a loaded model.
        tolerance: goal tolerance in metres (the world's ``goal_tolerance`` by convention).
        goal: the first goal, or None to wait for one.
    """

    def __init__(self, policy: Policy, tolerance: float = 0.3, goal: Optional[NavGoal] = None):
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a positive number, got {tolerance}")
        self.policy = policy
        self.tolerance = float(tolerance)
        self.goal: Optional[NavGoal] = None
        self.reached = False
        self.prev_cmd = (0.0, 0.0)
        if goal is not None:
            self.set_goal(goal)

    def set_goal(self, goal: NavGoal) -> None:
        """Follow a new goal from the next step on (clears ``reached``)."""
        self.goal = goal
        self.reached = False

    def step(self, pose: Sequence[float], ranges: np.ndarray) -> NavCommand:
        """The command for this observation; once the goal is reached it stays zero until
        :meth:`set_goal` is called again.

        Raises:
            BadInput: a bad observation (the previous command is then reset to zero, as
                the caller is expected to send a zero command).
            RuntimeError: no goal set.
        """
        if self.goal is None:
            raise RuntimeError("no goal set")
        if self.reached:
            p = np.asarray(pose, dtype=np.float64)
            d = math.hypot(self.goal.x - p[0], self.goal.y - p[1]) if p.shape == (3,) else math.nan
            self.prev_cmd = (0.0, 0.0)
            return NavCommand(0.0, 0.0, True, d)
        try:
            cmd = compute_command(self.policy, pose, ranges, self.prev_cmd, self.goal, self.tolerance)
        except BadInput:
            self.prev_cmd = (0.0, 0.0)
            raise
        if cmd.reached:
            self.reached = True
            log.info("goal %s (%.2f, %.2f) reached, distance %.3f m", self.goal.name or "<unnamed>",
                     self.goal.x, self.goal.y, cmd.distance)
        self.prev_cmd = (cmd.v, cmd.omega)
        return cmd

    def zero(self) -> None:
        """Record that a zero command was sent (e.g. after bad input)."""
        self.prev_cmd = (0.0, 0.0)


@dataclass
class Rollout:
    """The outcome of :func:`drive` in an in-process world."""

    event: str  #: 'goal', 'collision' or 'timeout'
    steps: int
    path: list = field(default_factory=list)  #: (x, y, yaw) per step, start included
    commands: list = field(default_factory=list)  #: (v, omega) sent per step


def drive(world, navigator: Navigator, max_steps: int = 600) -> Rollout:
    """Drive a :class:`sim_bridge.world.World` (already reset) with the navigator until the
    goal is reached, the robot collides, or ``max_steps`` control steps pass.

    The loop mirrors ``navigator_node`` over ``sim_node``: observe pose and scan, send the
    command, step the world with it.
    """
    path = [world.pose]
    commands = []
    for k in range(max_steps):
        cmd = navigator.step(world.pose, world.scan())
        if cmd.reached:
            return Rollout("goal", k, path, commands)
        res = world.step(cmd.v, cmd.omega)
        path.append(world.pose)
        commands.append((cmd.v, cmd.omega))
        if res.collided:
            return Rollout("collision", k + 1, path, commands)
    cmd = navigator.step(world.pose, world.scan())
    return Rollout("goal" if cmd.reached else "timeout", max_steps, path, commands)
