"""``sim_node``: the PyBullet world as a ROS 2 node. It owns simulated time.

Every control period (``1 / rate_hz`` seconds of sim time) it applies the latest ``cmd_vel``,
steps the :class:`sim_bridge.world.World` once and publishes, all stamped with the new sim time:

- ``/clock`` (rosgraph_msgs/Clock), first, so ``use_sim_time`` nodes see the time before the data;
- ``odom`` (nav_msgs/Odometry, reliable): pose in ``odom_frame``, child ``base_frame``, twist
  (the applied v and omega) in ``base_frame``;
- ``scan`` (sensor_msgs/LaserScan, sensor-data QoS) in ``laser_frame`` (at the robot centre,
  facing forward): the world's beams, ``inf`` where nothing is within ``range_max``;
- ``collision`` (std_msgs/Bool, reliable): whether the robot touched an obstacle this step
  (the move is then undone: the robot stays where it was, as one pressed against a wall);
- ``/tf`` (tf2_msgs/TFMessage): ``odom_frame -> base_frame``, the odometry pose, with the
  odometry's stamp; ``/tf_static`` (transient-local): ``base_frame -> laser_frame`` (identity:
  the laser sits at the robot centre, facing forward), stamped with the first scan's stamp.
  Frames follow REP 105; under a namespace give them a prefix (``robot1/odom``, see the
  launch files' ``frame_prefix``). Without the tf2_msgs package the node warns once and runs
  without TF (the venv set-up builds it: ``tools/build_tf2_msgs.sh``).

It subscribes ``cmd_vel`` (reliable; ``linear.x`` and ``angular.z``): geometry_msgs/Twist, or
geometry_msgs/TwistStamped with ``enable_stamped_cmd_vel`` (the name and meaning Nav2 uses on
Jazzy; staleness counts from arrival either way, the stamp is not trusted as a clock).
A command older than ``cmd_timeout`` seconds of sim time counts as zero; a non-finite one is
rejected and one beyond the robot's limits is clamped (throttled warnings both). The service
``~/reset`` (std_srvs/Trigger) starts a new episode. Topic names are relative, so a namespace
runs a second robot; only ``/clock`` is absolute.

Time rule: the world advances exactly ``1 / rate_hz`` per step (rounded to a whole number of
nanoseconds), which replaces the world file's ``dt`` (0.1 s in every shipped world, i.e. the
default rate of 10 Hz). Sim time is kept as an integer count of steps since the node started,
and every stamp is ``steps * dt_ns``: exact, never a sum of floats. The wall-clock
pace is ``real_time_factor`` times real time, or as fast as possible when it is 0.

All computing is in :mod:`sim_bridge.world`; this file converts messages.
A malformed world file or parameter exits at start with one line naming it, exit code 2.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.params import declare
from gr_drl_ros.nodes.process import run_node
from gr_drl_ros.nodes.sim_params import DEFAULTS, LIVE, SPECS
from gr_drl_ros.nodes.conversions import NS_PER_S, ns_to_stamp, yaw_to_quaternion
from sim_bridge.world import World
from sim_bridge.world_config import WorldConfig, WorldConfigError, load_world

try:  # not on PyPI: the venv set-up builds it (tools/build_tf2_msgs.sh); a ROS install has it
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None


@dataclass(frozen=True)
class SimParams:
    """The node's parameters; defaults, ranges and descriptions are :data:`~gr_drl_ros.nodes.sim_params.SPECS`'s."""

    world: str = DEFAULTS["world"]  #: shipped world name or YAML path
    rate_hz: float = DEFAULTS["rate_hz"]  #: control rate; the world steps 1/rate_hz of sim time per step
    real_time_factor: float = DEFAULTS["real_time_factor"]  #: sim seconds per wall second; 0 = as fast as possible
    seed: int = DEFAULTS["seed"]  #: seeds the world; episode k (k resets so far) uses seed + k
    start_x: float = DEFAULTS["start_x"]  #: start position; NaN = drawn from the world's start region
    start_y: float = DEFAULTS["start_y"]
    start_yaw: float = DEFAULTS["start_yaw"]  #: start heading; NaN = drawn (middle of start_yaw if x, y given)
    moving_obstacles: int = DEFAULTS["moving_obstacles"]  #: number of moving obstacles; -1 = the world's count
    odom_frame: str = DEFAULTS["odom_frame"]
    base_frame: str = DEFAULTS["base_frame"]
    laser_frame: str = DEFAULTS["laser_frame"]
    cmd_timeout: float = DEFAULTS["cmd_timeout"]  #: seconds of sim time after which a command counts as zero
    laser_threads: int = DEFAULTS["laser_threads"]  #: threads for the laser's ray casting; 0 = all cores
    enable_stamped_cmd_vel: bool = DEFAULTS["enable_stamped_cmd_vel"]  #: cmd_vel is TwistStamped or Twist


class SimNode(Node):
    """The simulator node (see the module docstring).

    Raises:
        WorldConfigError: the world file is malformed.
        ValueError: a parameter is out of range or of the wrong type (message names it).
    """

    def __init__(self, **kwargs):
        super().__init__("sim_node", **kwargs)
        try:
            declare(self, SPECS, strict=True)
        except ParameterException as e:  # wrong type or out of range, from -p or a params file
            raise ValueError(f"bad parameter: {e}") from None
        self.params = self._read()
        problem = self._check(self.params)
        if problem:
            raise ValueError(problem)
        cfg = load_world(self.params.world)
        self.world_file_dt = cfg.dt
        #: one step of sim time in integer nanoseconds; the world steps exactly this (as float s)
        self.dt_ns = round(NS_PER_S / self.params.rate_hz)
        self.cfg: WorldConfig = replace(cfg, dt=self.dt_ns / NS_PER_S)
        self.world = World(self.cfg, seed=self.params.seed, block_on_collision=True,
                           laser_threads=self.params.laser_threads)
        problem = self._check_start(self.params)
        if problem:
            self.world.close()
            raise ValueError(problem)
        self.episode = 0
        self.steps = 0  #: world steps since the node started (monotonic across resets): the clock
        self._cmd = (0.0, 0.0)
        self._cmd_time = -math.inf
        self._published_initial = False
        self._published_static = False
        self._collisions = 0
        self._start_episode()

        self.pub_clock = self.create_publisher(Clock, qos.CLOCK, qos.CLOCK_QOS)
        self.pub_odom = self.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
        self.pub_scan = self.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
        self.pub_collision = self.create_publisher(Bool, qos.COLLISION, qos.RELIABLE_QOS)
        self.pub_tf = self.pub_tf_static = None
        if TFMessage is not None:
            self.pub_tf = self.create_publisher(TFMessage, qos.TF, qos.TF_QOS)
            self.pub_tf_static = self.create_publisher(TFMessage, qos.TF_STATIC, qos.TF_STATIC_QOS)
        else:
            self.get_logger().warning("tf2_msgs is not installed: no TF on /tf and /tf_static "
                                      "(build it into the venv: tools/build_tf2_msgs.sh VENV)")
        cmd_type = TwistStamped if self.params.enable_stamped_cmd_vel else Twist
        self.create_subscription(cmd_type, qos.CMD_VEL, self._on_cmd, qos.RELIABLE_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self._scan_msg = self._scan_template()
        self.timer = None
        self._make_timer()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(self.summary())

    # ---- parameters -------------------------------------------------------------------------

    def _read(self) -> SimParams:
        g = self.get_parameter
        return SimParams(**{f: g(f).value for f in SimParams.__dataclass_fields__})

    @staticmethod
    def _check(p: SimParams) -> Optional[str]:
        """A reason the parameters are unusable, or None (ranges are checked by rclpy)."""
        for name in ("odom_frame", "base_frame", "laser_frame"):
            if not getattr(p, name):
                return f"parameter '{name}' must be a non-empty frame id, got ''"
        for name in ("start_x", "start_y", "start_yaw"):
            v = getattr(p, name)
            if math.isinf(v):
                return f"parameter '{name}' must be finite or NaN (= drawn), got {v}"
        if math.isnan(p.start_x) != math.isnan(p.start_y):
            return (f"parameters 'start_x' and 'start_y' must both be set or both NaN, "
                    f"got start_x={p.start_x}, start_y={p.start_y}")
        return None

    def _check_start(self, p: SimParams) -> Optional[str]:
        """A reason the start position is unusable in this world, or None."""
        if math.isnan(p.start_x):
            return None
        a, r = self.cfg.arena, self.cfg.robot.radius
        if not (a.x_min + r <= p.start_x <= a.x_max - r and a.y_min + r <= p.start_y <= a.y_max - r):
            return (f"parameters 'start_x', 'start_y': ({p.start_x}, {p.start_y}) puts the robot outside "
                    f"the arena x [{a.x_min}, {a.x_max}], y [{a.y_min}, {a.y_max}] of world '{self.cfg.name}'")
        if self.world.occupied(p.start_x, p.start_y, 0.0):
            return f"parameters 'start_x', 'start_y': ({p.start_x}, {p.start_y}) is inside an obstacle"
        return None

    def _on_set_parameters(self, params) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        for name in new:
            if name not in LIVE:
                return SetParametersResult(successful=False, reason=f"parameter '{name}' is read-only")
        try:
            cand = replace(self.params, **new)
        except TypeError as e:
            return SetParametersResult(successful=False, reason=str(e))
        problem = self._check(cand) or self._check_start(cand)
        if problem:
            return SetParametersResult(successful=False, reason=problem)
        old = self.params
        self.params = cand
        if cand.real_time_factor != old.real_time_factor:
            self._make_timer()
        return SetParametersResult(successful=True)

    # ---- episode ----------------------------------------------------------------------------

    def _start_pose(self, p: SimParams) -> Optional[tuple[float, float, float]]:
        if math.isnan(p.start_x):
            return None
        yaw = p.start_yaw if not math.isnan(p.start_yaw) else 0.5 * sum(self.cfg.start_yaw)
        return p.start_x, p.start_y, yaw

    def _start_episode(self) -> None:
        p = self.params
        self.world.reset(start=self._start_pose(p), seed=p.seed + self.episode,
                         moving_count=None if p.moving_obstacles < 0 else p.moving_obstacles)
        self._cmd, self._cmd_time = (0.0, 0.0), -math.inf

    def _on_reset(self, request, response):
        try:
            self.episode += 1
            self._start_episode()  # published at the next step: stamps never repeat
            x, y, yaw = self.world.pose
            response.success = True
            response.message = (f"episode {self.episode} (seed {self.params.seed + self.episode}): start "
                                f"({x:.3f}, {y:.3f}, {yaw:.3f}), {len(self.world.moving_xy)} moving obstacles")
            self.get_logger().info(f"reset: {response.message}")
        except Exception as e:  # a reset must never take the simulator down
            response.success = False
            response.message = f"reset failed: {e}"
            self.get_logger().error(response.message)
        return response

    # ---- commands ---------------------------------------------------------------------------

    @property
    def sim_ns(self) -> int:
        """Sim time in integer nanoseconds since the node started."""
        return self.steps * self.dt_ns

    @property
    def sim_time(self) -> float:
        """Sim time in seconds since the node started (for logs and the command timeout)."""
        return self.sim_ns / NS_PER_S

    def _on_cmd(self, msg) -> None:
        try:
            twist = msg.twist if isinstance(msg, TwistStamped) else msg
            v, w = float(twist.linear.x), float(twist.angular.z)
            if not (math.isfinite(v) and math.isfinite(w)):
                self.get_logger().warning(
                    f"cmd_vel rejected: linear.x={v}, angular.z={w} must be finite (keeping the previous command)",
                    throttle_duration_sec=2.0)
                return
            cv, cw = self.world.clamp_command(v, w)
            if (cv, cw) != (v, w):
                r = self.cfg.robot
                self.get_logger().warning(
                    f"cmd_vel clamped: linear.x={v} to {cv} (range [0, {r.v_max}]), angular.z={w} to {cw} "
                    f"(range [{-r.omega_max}, {r.omega_max}])", throttle_duration_sec=2.0)
            self._cmd, self._cmd_time = (cv, cw), self.sim_time
        except Exception as e:  # never die on a message
            self.get_logger().error(f"cmd_vel ignored: {e}", throttle_duration_sec=2.0)

    def current_command(self) -> tuple[float, float]:
        """The command for the next step: the latest one, or zero once it is stale."""
        if self.sim_time - self._cmd_time > self.params.cmd_timeout + 1e-9:
            return 0.0, 0.0
        return self._cmd

    # ---- stepping ---------------------------------------------------------------------------

    def _make_timer(self) -> None:
        if self.timer is not None:
            self.destroy_timer(self.timer)
        rtf = self.params.real_time_factor
        period = self.cfg.dt / rtf if rtf > 0 else 0.0
        self.timer = self.create_timer(period, self._on_tick)

    def _on_tick(self) -> None:
        try:
            if not self._published_initial:
                self._published_initial = True
                self._publish_state(collided=False)
                return
            v, w = self.current_command()
            res = self.world.step(v, w)
            self.steps += 1
            if res.collided:
                self._collisions += 1
                x, y, _ = self.world.pose
                self.get_logger().warning(
                    f"collision at t={self.sim_time:.1f} s near ({x:.2f}, {y:.2f}): the move was undone "
                    f"({self._collisions} collision steps so far)", throttle_duration_sec=2.0)
            self._publish_state(collided=res.collided)
        except Exception as e:  # keep the clock running whatever happened
            if not self.context.ok():
                return  # shutting down (Ctrl-C arrived mid-step): nothing to report
            self.get_logger().error(f"step failed: {e}", throttle_duration_sec=2.0)

    def _stamp(self) -> Time:
        t = Time()
        ns_to_stamp(self.sim_ns, t)
        return t

    def _publish_state(self, collided: bool) -> None:
        p, w = self.params, self.world
        stamp = self._stamp()
        self.pub_clock.publish(Clock(clock=stamp))

        od = Odometry()
        od.header.stamp, od.header.frame_id, od.child_frame_id = stamp, p.odom_frame, p.base_frame
        x, y, yaw = w.pose
        od.pose.pose.position.x, od.pose.pose.position.y = float(x), float(y)
        q = od.pose.pose.orientation
        q.x, q.y, q.z, q.w = yaw_to_quaternion(yaw)
        od.twist.twist.linear.x, od.twist.twist.angular.z = float(w.v), float(w.omega)
        self.pub_odom.publish(od)
        if self.pub_tf is not None:
            tf = TransformStamped(header=od.header, child_frame_id=p.base_frame)
            tf.transform.translation.x, tf.transform.translation.y = od.pose.pose.position.x, od.pose.pose.position.y
            tf.transform.rotation = od.pose.pose.orientation
            self.pub_tf.publish(TFMessage(transforms=[tf]))
            if not self._published_static:
                self._publish_static_tf(stamp)

        sc = self._scan_msg
        sc.header.stamp, sc.header.frame_id = stamp, p.laser_frame
        r = w.scan()
        sc.ranges = np.where(r > self.cfg.laser.range_max, np.inf, r).astype(np.float32).tolist()
        self.pub_scan.publish(sc)
        self.pub_collision.publish(Bool(data=bool(collided)))

    def _publish_static_tf(self, stamp: Time) -> None:
        """``base_frame -> laser_frame`` once, latched (the laser is at the robot centre)."""
        p = self.params
        tf = TransformStamped(child_frame_id=p.laser_frame)
        tf.header.stamp, tf.header.frame_id = stamp, p.base_frame
        tf.transform.rotation.w = 1.0
        self.pub_tf_static.publish(TFMessage(transforms=[tf]))
        self._published_static = True

    def _scan_template(self) -> LaserScan:
        lz, ang = self.cfg.laser, self.world.beam_angles
        sc = LaserScan()
        sc.angle_min, sc.angle_max = float(ang[0]), float(ang[-1])
        sc.angle_increment = float((ang[-1] - ang[0]) / (len(ang) - 1))
        sc.time_increment = 0.0
        sc.scan_time = float(self.cfg.dt)
        sc.range_min, sc.range_max = float(lz.range_min), float(lz.range_max)
        return sc

    def summary(self) -> str:
        """One line describing the world and the run."""
        c, p, w = self.cfg, self.params, self.world
        a, lz, r = c.arena, c.laser, c.robot
        x, y, yaw = w.pose
        rtf = "as fast as possible" if p.real_time_factor == 0 else f"x{p.real_time_factor:g} real time"
        dt_note = "" if abs(c.dt - self.world_file_dt) < 1e-12 else f" (world file dt {self.world_file_dt:g} s overridden)"
        return (f"world '{c.name}' ({c.source}): arena {a.x_max - a.x_min:g} x {a.y_max - a.y_min:g} m, "
                f"{len(c.boxes)} boxes, {len(c.cylinders)} cylinders, {len(w.moving_xy)} moving obstacles, "
                f"{len(c.goals)} goals [{' '.join(g.name for g in c.goals)}]; robot r={r.radius:g} m "
                f"v_max {r.v_max:g} m/s omega_max {r.omega_max:g} rad/s; laser {lz.beams} beams over "
                f"{math.degrees(lz.fov):g} deg, {lz.range_min:g}-{lz.range_max:g} m; {p.rate_hz:g} Hz "
                f"(dt {c.dt:g} s){dt_note}, {rtf}, seed {p.seed}, start ({x:.2f}, {y:.2f}, {yaw:.2f}); "
                f"cmd_vel {'TwistStamped' if p.enable_stamped_cmd_vel else 'Twist'}")


def main(args: Optional[list[str]] = None) -> int:
    """Run the simulator node until Ctrl-C; returns the exit code (2 on a bad world/parameter)."""
    def report(e: Exception) -> None:
        rclpy.logging.get_logger("sim_node").error(str(e))

    return run_node(SimNode, (WorldConfigError, ValueError), report, args, cleanup=lambda node: node.world.close())


if __name__ == "__main__":
    sys.exit(main())
