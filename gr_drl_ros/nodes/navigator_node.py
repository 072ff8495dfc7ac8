"""``navigator_node``: the observed agent. Drives the robot to its goal with the TD3 actor, or
with ``agent`` set, with an agent of the evaluation's zoo (``planner``, ``dwa``, ``teleop``:
:class:`gr_drl_ros.evaluation.zoo_navigator.ZooNavigator`, planning on the ``world`` file's map),
a robot the recogniser was not trained as.

Subscribes ``odom`` (nav_msgs/Odometry, reliable) and ``scan`` (sensor_msgs/LaserScan,
sensor-data QoS); once per scan (= once per control step of ``sim_node``) it pairs the scan
with the odometry of the same step, builds the state as training did and publishes the
actor's command on ``cmd_vel``: geometry_msgs/Twist, or with ``enable_stamped_cmd_vel`` (the
name and meaning Nav2 uses on Jazzy) geometry_msgs/TwistStamped, stamped with the scan's
stamp (the observation it acts on) in the odometry's ``child_frame_id``. The goal comes from the parameters
(``goal_name`` looked up in the ``world`` file, by default the simulator's default world
and ``''`` for none, or ``goal_x``/``goal_y``) or from the
``goal`` topic (geometry_msgs/PoseStamped; a new goal mid-run is followed at once). Inside
``goal_tolerance`` it publishes one zero twist, logs once and waits for a new goal.

Ground truth for evaluation (the recogniser never reads it), both latched:
- ``true_goal`` (geometry_msgs/PoseStamped): the goal position in the odometry frame
  (``header.frame_id`` = ``frame_id`` parameter, ``header.stamp`` = when it was adopted);
- ``true_goal/name`` (std_msgs/String): its id (``G3``), or ``""`` for a goal given by
  coordinates that match no goal of the ``world`` file.

All the computing is in :mod:`gr_drl_ros.core.navigator`; this file converts messages.
A missing, corrupt or mismatched model exits with one clear message and exit code 2.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Optional

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from gr_drl_ros.nodes.navigator_params import SPECS
from gr_drl_ros.nodes.params import declare
from gr_drl_ros.nodes.process import run_node
from gr_drl_ros import paths
from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.conversions import NS_PER_S, ns_to_stamp, odom_pose, scan_ranges, stamp_to_ns
from gr_drl_ros.core.navigator import BadInput, NavGoal, Navigator, load_for
from gr_drl_ros.core.td3 import ModelLoadError

#: goal positions closer than this to a world goal take that goal's name
NAME_MATCH_M = 1e-3


@dataclass(frozen=True)
class NavigatorParams:
    """The node's parameters (declared from :data:`~gr_drl_ros.nodes.navigator_params.SPECS`)."""

    model: str
    world: str
    goal_name: str
    goal_x: float
    goal_y: float
    goal_tolerance: float
    frame_id: str
    enable_stamped_cmd_vel: bool = False
    agent: str = ""
    agent_seed: int = 0


class NavigatorNode(Node):
    """The TD3 navigator as a ROS 2 node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("navigator_node", **kwargs)
        try:
            self._declare()
        except ParameterException as e:  # wrong type or out of range, from -p or a params file
            raise ValueError(f"bad parameter: {e}") from None
        self.params = self._read()
        self.world_cfg = None
        world_spec = None
        if self.params.world:
            from sim_bridge.world_config import load_world
            from gr_drl_ros.training.nav_env import spec_for

            self.world_cfg = load_world(self.params.world)
            world_spec = spec_for(self.world_cfg)
        problem = self._check(self.params)
        if problem:
            raise ValueError(problem)
        if self.params.agent:
            from gr_drl_ros.evaluation.zoo_navigator import ZooNavigator

            self.nav = ZooNavigator(self.params.agent, self.world_cfg, self.params.goal_tolerance,
                                    self.params.agent_seed)
            driver = f"agent {self.params.agent} (seed {self.params.agent_seed})"
        else:
            self.nav = self._td3_navigator(world_spec)
            p = self.nav.policy
            driver = f"model {p.path} (state dim {p.spec.dim}, {p.spec.beams} beams)"

        self._odom: Optional[tuple[int, tuple[float, float, float]]] = None  # (stamp ns, pose)
        self._base_frame = ""  # child_frame_id of the latest odometry: the frame of a TwistStamped
        self._pending_scan: Optional[tuple[int, object]] = None  # (stamp ns, ranges)
        self._last_step_stamp: Optional[int] = None
        self._announced_wait = False

        cmd_type = TwistStamped if self.params.enable_stamped_cmd_vel else Twist
        self.cmd_pub = self.create_publisher(cmd_type, qos.CMD_VEL, qos.RELIABLE_QOS)
        self.goal_pub = self.create_publisher(PoseStamped, qos.TRUE_GOAL, qos.LATCHED_QOS)
        self.goal_name_pub = self.create_publisher(String, qos.TRUE_GOAL_NAME, qos.LATCHED_QOS)
        self.create_subscription(Odometry, qos.ODOM, self._on_odom, qos.RELIABLE_QOS)
        self.create_subscription(LaserScan, qos.SCAN, self._on_scan, qos.SENSOR_QOS)
        self.create_subscription(PoseStamped, qos.NAV_GOAL, self._on_goal, qos.RELIABLE_QOS)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        goal = self._goal_from_params(self.params)
        self.get_logger().info(f"{driver}; world {self.params.world or '<none>'}; cmd_vel {cmd_type.__name__}")
        if goal is not None:
            self._set_goal(goal, "parameters")
        else:
            self.get_logger().info(f"no goal yet: set goal_name/goal_x+goal_y or publish on '{qos.NAV_GOAL}'")

    def _td3_navigator(self, world_spec) -> Navigator:
        import torch

        torch.set_num_threads(1)  # one small MLP per step; threads only contend with the sim
        try:
            model_path = paths.resolve(self.params.model)
        except FileNotFoundError as e:
            raise ModelLoadError(f"model file not found: {e}") from None
        return Navigator(load_for(model_path, world_spec), self.params.goal_tolerance)

    # ---- parameters ---------------------------------------------------------------------------

    def _declare(self) -> None:
        """Every parameter of :data:`~gr_drl_ros.nodes.navigator_params.SPECS`, with its descriptor
        (rclpy refuses a start-up value of the wrong type or out of range; :meth:`_check` the rest)."""
        declare(self, SPECS, strict=True)

    def _read(self, overrides: Optional[dict] = None) -> NavigatorParams:
        vals = {n: self.get_parameter(n).value for n in NavigatorParams.__dataclass_fields__}
        vals.update(overrides or {})
        return NavigatorParams(model=str(vals["model"]), world=str(vals["world"]),
                               goal_name=str(vals["goal_name"]), goal_x=float(vals["goal_x"]),
                               goal_y=float(vals["goal_y"]), goal_tolerance=float(vals["goal_tolerance"]),
                               frame_id=str(vals["frame_id"]),
                               enable_stamped_cmd_vel=bool(vals["enable_stamped_cmd_vel"]),
                               agent=str(vals["agent"]).strip(), agent_seed=int(vals["agent_seed"]))

    def _check(self, p: NavigatorParams) -> Optional[str]:
        """The reason ``p`` is invalid, or None."""
        if p.agent:
            from gr_drl_ros.evaluation.zoo_navigator import check_navigator_agent

            if self.world_cfg is None:
                return f"agent '{p.agent}' needs the 'world' parameter (the map it plans on)"
            try:
                check_navigator_agent(p.agent)
            except ValueError as e:
                return str(e)
        if p.goal_name:
            if self.world_cfg is None:
                return f"goal_name '{p.goal_name}' needs the 'world' parameter to look it up"
            names = [g.name for g in self.world_cfg.goals]
            if p.goal_name not in names:
                return f"goal_name '{p.goal_name}' is not a goal of world '{self.world_cfg.name}' (has {names})"
        for n in ("goal_x", "goal_y"):
            v = getattr(p, n)
            if math.isinf(v):
                return f"{n} must be finite (or NaN for none), got {v}"
        if math.isnan(p.goal_x) != math.isnan(p.goal_y):
            return f"goal_x and goal_y must be set together, got ({p.goal_x}, {p.goal_y})"
        if not (math.isfinite(p.goal_tolerance) and p.goal_tolerance > 0):
            return f"goal_tolerance must be > 0, got {p.goal_tolerance}"
        return None

    def _validate(self, params) -> SetParametersResult:
        try:
            p = self._read({q.name: q.value for q in params})
        except (TypeError, ValueError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        reason = self._check(p)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply(self, params) -> None:
        changed = {q.name for q in params}
        self.params = self._read()
        self.nav.tolerance = self.params.goal_tolerance
        if changed & {"goal_name", "goal_x", "goal_y"}:
            goal = self._goal_from_params(self.params)
            if goal is not None:
                self._set_goal(goal, "parameters")

    # ---- goals --------------------------------------------------------------------------------

    def _name_for(self, x: float, y: float) -> str:
        for g in (self.world_cfg.goals if self.world_cfg else ()):
            if math.hypot(g.x - x, g.y - y) < NAME_MATCH_M:
                return g.name
        return ""

    def _goal_from_params(self, p: NavigatorParams) -> Optional[NavGoal]:
        if p.goal_name:
            g = self.world_cfg.goal_by_name(p.goal_name)
            return NavGoal(g.name, g.x, g.y)
        if not math.isnan(p.goal_x):
            return NavGoal(self._name_for(p.goal_x, p.goal_y), p.goal_x, p.goal_y)
        return None

    def _set_goal(self, goal: NavGoal, source: str) -> None:
        self.nav.set_goal(goal)
        self.goal_name_pub.publish(String(data=goal.name))
        msg = PoseStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.params.frame_id
        msg.pose.position.x, msg.pose.position.y = goal.x, goal.y
        msg.pose.orientation.w = 1.0
        self.goal_pub.publish(msg)
        self.get_logger().info(f"goal {goal.name or '<unnamed>'} ({goal.x:.2f}, {goal.y:.2f}) from {source}")

    def _on_goal(self, msg: PoseStamped) -> None:
        x, y = msg.pose.position.x, msg.pose.position.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.get_logger().warning(f"ignoring goal with non-finite position ({x}, {y})",
                                      throttle_duration_sec=2.0)
            return
        if msg.header.frame_id and msg.header.frame_id != self.params.frame_id:
            self.get_logger().warning(f"goal frame_id '{msg.header.frame_id}' is not '{self.params.frame_id}'; "
                                      "using the position as given (no TF here)", throttle_duration_sec=2.0)
        self._set_goal(NavGoal(self._name_for(x, y), x, y), f"topic '{qos.NAV_GOAL}'")

    # ---- control ------------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        self._odom = (stamp_to_ns(msg.header.stamp), odom_pose(msg))
        self._base_frame = msg.child_frame_id
        if self._pending_scan is not None and self._odom[0] >= self._pending_scan[0]:
            self._act(*self._pending_scan)

    def _on_scan(self, msg: LaserScan) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        ranges = scan_ranges(msg)
        if self._pending_scan is not None:
            # the odometry of the previous step never came: act on it with the latest pose
            self._act(*self._pending_scan)
        if self._last_step_stamp is not None and stamp < self._last_step_stamp:
            self.get_logger().warning(f"scan stamp went back ({stamp / NS_PER_S:.3f} s after "
                                      f"{self._last_step_stamp / NS_PER_S:.3f} s); restarting",
                                      throttle_duration_sec=2.0)
            self._last_step_stamp = None
        if self._odom is None or self._odom[0] < stamp:
            self._pending_scan = (stamp, ranges)  # wait for this step's odometry
        else:
            self._act(stamp, ranges)

    def _publish_cmd(self, stamp: int, v: float = 0.0, omega: float = 0.0) -> None:
        """The command for the observation stamped ``stamp`` (ns), as Twist or TwistStamped."""
        twist = Twist()
        twist.linear.x, twist.angular.z = float(v), float(omega)
        if not self.params.enable_stamped_cmd_vel:
            self.cmd_pub.publish(twist)
            return
        out = TwistStamped(twist=twist)
        t = Time()
        ns_to_stamp(stamp, t)
        out.header.stamp, out.header.frame_id = t, self._base_frame
        self.cmd_pub.publish(out)

    def _act(self, stamp: int, ranges) -> None:
        self._pending_scan = None
        if self._odom is None:
            self.get_logger().info("waiting for odometry", throttle_duration_sec=5.0)
            return
        self._last_step_stamp = stamp
        if self.nav.goal is None:
            if not self._announced_wait:
                self.get_logger().info(f"receiving odom and scan; waiting for a goal on '{qos.NAV_GOAL}'")
                self._announced_wait = True
            return
        was_reached = self.nav.reached
        try:
            cmd = self.nav.step(self._odom[1], ranges)
        except BadInput as e:
            self.get_logger().warning(f"bad observation at t={stamp / NS_PER_S:.2f} s: {e}; sending a zero "
                                      "command", throttle_duration_sec=2.0)
            self._publish_cmd(stamp)
            return
        if cmd.reached:
            if not was_reached:
                self._publish_cmd(stamp)
                g = self.nav.goal
                self.get_logger().info(f"goal {g.name or '<unnamed>'} reached at t={stamp / NS_PER_S:.2f} s "
                                       f"(distance {cmd.distance:.3f} m)")
            return
        self._publish_cmd(stamp, cmd.v, cmd.omega)


def main(args=None) -> int:
    """Run the node; exit code 2 on a bad model, world or goal parameter."""
    def report(e: Exception) -> None:
        print(f"navigator_node: error: {e}", file=sys.stderr, flush=True)

    # WorldConfigError is a ValueError
    return run_node(NavigatorNode, (ModelLoadError, ValueError, KeyError), report, args, leave_fast=True)


if __name__ == "__main__":
    sys.exit(main())
