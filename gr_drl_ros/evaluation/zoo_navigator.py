"""A zoo agent (``planner``, ``dwa``, ``teleop``) as the brain of ``navigator_node``.

The evaluation's observed robots (:mod:`gr_drl_ros.evaluation.agents`) drive an in-process
:class:`sim_bridge.world.World`. :class:`ZooNavigator` lets the same controllers drive a robot
over ROS, from odometry and scans, with the interface of
:class:`gr_drl_ros.core.navigator.Navigator` (``set_goal``, ``step``, ``reached``,
``tolerance``), so that the live demo can show the recogniser watching a robot it was not
trained as.

What a controller reads of its world comes from the world file (:class:`MapView`): its static
geometry (the map the planners plan on; moving obstacles are seen through the laser, as in the
evaluation), its laser's beam angles, its robot's limits, and the robot's pose when the
controller starts on a goal. On a shipped world and the same poses and scans, the commands are
the evaluation's to the bit (``test/test_agents.py``). No rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.core.navigator import NavCommand, NavGoal, validate_observation
from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.evaluation.agents import make_agent, parse_agent_spec
from sim_bridge.geometry import beam_angles
from sim_bridge.world_config import Goal, WorldConfig

#: the zoo agents a navigator can drive with (a TD3 policy is the node's ``model``)
NAVIGATOR_AGENTS = ("planner", "dwa", "teleop")


@dataclass(frozen=True)
class MapView:
    """A world file as a zoo controller reads its world: geometry, laser, limits, the pose now."""

    cfg: WorldConfig
    pose: tuple

    @property
    def boxes(self) -> tuple:
        return tuple(self.cfg.boxes)

    @property
    def cylinders(self) -> tuple:
        return tuple(self.cfg.cylinders)

    @property
    def beam_angles(self) -> np.ndarray:
        return beam_angles(self.cfg.laser)

    def clamp_command(self, v: float, omega: float) -> tuple[float, float]:
        """The simulator's clamp (:meth:`sim_bridge.world_config.RobotSpec.clamp`)."""
        return self.cfg.robot.clamp(v, omega)


def check_navigator_agent(spec: str) -> None:
    """Refuse a spec the navigator cannot drive with.

    Raises:
        ValueError: an unknown agent, parameter or value (see
            :func:`gr_drl_ros.evaluation.agents.parse_agent_spec`), or a TD3 agent (the
            navigator's own ``model`` drives with a policy).
    """
    kind = parse_agent_spec(spec, "unused").kind
    if kind not in NAVIGATOR_AGENTS:
        raise ValueError(f"agent {spec!r}: the navigator drives with one of {', '.join(NAVIGATOR_AGENTS)} "
                         f"(for a TD3 policy leave agent empty and set model)")


class ZooNavigator:
    """Drives to one goal at a time with a zoo controller; the same goal-reached rule as
    :class:`gr_drl_ros.core.navigator.Navigator` (below ``tolerance``, sticky until a new goal).

    Args:
        spec: ``planner``, ``dwa`` or ``teleop``, with ``:key=value,...`` (``docs/evaluation.md``).
        world: the world file the robot drives in (its map and robot).
        tolerance: goal tolerance in metres.
        seed: the trial seed a controller draws its habits from (``teleop``'s pauses and wrong turns).
    Raises:
        ValueError: see :func:`check_navigator_agent`; a tolerance that is not > 0.
    """

    def __init__(self, spec: str, world: WorldConfig, tolerance: float = 0.3, seed: int = 0):
        check_navigator_agent(spec)
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a positive number, got {tolerance}")
        self.spec, self.world, self.seed = spec, world, int(seed)
        self.controller = make_agent(spec)
        self.tolerance = float(tolerance)
        self.goal: Optional[NavGoal] = None
        self.reached = False
        self.prev_cmd = (0.0, 0.0)
        self._started = False
        self._obs_spec = StateSpec(beams=world.laser.beams, range_max=world.laser.range_max,
                                   v_max=world.robot.v_max, omega_max=world.robot.omega_max)

    def set_goal(self, goal: NavGoal) -> None:
        """Follow a new goal from the next step on: the controller starts (plans) there, from
        the pose of that step."""
        self.goal = goal
        self.reached = False
        self._started = False

    def step(self, pose: Sequence[float], ranges: np.ndarray) -> NavCommand:
        """The command for this observation (zero once the goal is reached).

        Raises:
            BadInput: a bad observation (see :func:`gr_drl_ros.core.navigator.validate_observation`).
            RuntimeError: no goal set.
        """
        if self.goal is None:
            raise RuntimeError("no goal set")
        try:
            p, r, _ = validate_observation(pose, ranges, self.prev_cmd, self._obs_spec)
        except ValueError:
            self.prev_cmd = (0.0, 0.0)
            raise
        dist = math.hypot(self.goal.x - p[0], self.goal.y - p[1])
        if self.reached or dist < self.tolerance:
            self.reached, self.prev_cmd = True, (0.0, 0.0)
            return NavCommand(0.0, 0.0, True, dist)
        view = MapView(self.world, (float(p[0]), float(p[1]), float(p[2])))
        if not self._started:
            self.controller.reset(view, Goal(self.goal.name, self.goal.x, self.goal.y), seed=self.seed)
            self._started = True
        v, omega = view.clamp_command(*self.controller.act(tuple(p), r, self.prev_cmd))
        self.prev_cmd = (float(v), float(omega))
        return NavCommand(float(v), float(omega), False, dist)

    def zero(self) -> None:
        """Record that a zero command was sent (e.g. after bad input)."""
        self.prev_cmd = (0.0, 0.0)
