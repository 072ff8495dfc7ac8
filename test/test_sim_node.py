"""``sim_node`` as its own process, talked to over DDS from the test process (loopback, own
domain id): topics and stamps, motion under ``cmd_vel``, stale commands, bad commands, the
reset service, live parameters, params files and ``-p`` overrides, a namespace, and a
malformed world file.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.conversions import odom_pose, stamp_to_sec
from ros_helpers import spin_until
from sim_bridge.world import World
from sim_bridge.world_config import load_world

DT = 0.1


class Probe:
    """A test-side node: records odom/scan/clock/collision, publishes cmd_vel (geometry_msgs/Twist,
    or TwistStamped with ``stamped``)."""

    def __init__(self, ros, ns: str = "", stamped: bool = False):
        self.node = rclpy.create_node("probe", context=ros.context)
        self.ex = SingleThreadedExecutor(context=ros.context)
        self.ex.add_node(self.node)
        pre = f"{ns}/" if ns else ""
        self.odom: list[Odometry] = []
        self.scan: list[LaserScan] = []
        self.clock: list[float] = []
        self.collision: list[bool] = []
        n = self.node
        n.create_subscription(Odometry, pre + qos.ODOM, self.odom.append, qos.RELIABLE_QOS)
        n.create_subscription(LaserScan, pre + qos.SCAN, self.scan.append, qos.SENSOR_QOS)
        n.create_subscription(Clock, qos.CLOCK, lambda m: self.clock.append(stamp_to_sec(m.clock)), qos.CLOCK_QOS)
        n.create_subscription(Bool, pre + qos.COLLISION, lambda m: self.collision.append(m.data), qos.RELIABLE_QOS)
        self.stamped = stamped
        self.cmd_pub = n.create_publisher(TwistStamped if stamped else Twist, pre + qos.CMD_VEL, qos.RELIABLE_QOS)
        self.cmd = None  #: (v, w) published at 20 Hz wall while set
        n.create_timer(0.05, self._send)

    def _send(self):
        if self.cmd is not None:
            t = Twist()
            t.linear.x, t.angular.z = self.cmd
            if self.stamped:
                t = TwistStamped(twist=t)
                t.header.stamp = self.node.get_clock().now().to_msg()
            self.cmd_pub.publish(t)

    def spin_until(self, pred, timeout: float) -> bool:
        return spin_until(self.node, pred, timeout, executor=self.ex)

    def spin_for_odoms(self, n: int, timeout: float = 30.0) -> list[Odometry]:
        start = len(self.odom)
        assert self.spin_until(lambda: len(self.odom) >= start + n, timeout), "odom stopped arriving"
        return self.odom[start:]

    def call(self, client, request, timeout: float = 20.0):
        assert client.wait_for_service(timeout_sec=timeout), f"service {client.srv_name} not available"
        fut = client.call_async(request)
        assert self.spin_until(fut.done, timeout), f"service {client.srv_name} did not answer"
        return fut.result()

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def _pose(m: Odometry) -> tuple[float, float, float]:
    return odom_pose(m)


def _stamp(m) -> float:
    return stamp_to_sec(m.header.stamp)


def _set_param(probe: Probe, name: str, value):
    client = probe.node.create_client(SetParameters, "/sim_node/set_parameters")
    if isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    req = SetParameters.Request(parameters=[ParameterMsg(name=name, value=pv)])
    return probe.call(client, req).results[0]


def test_topics_motion_stale_bad_commands_reset_and_live_parameters(ros):
    proc = ros.start("sim_node", "--ros-args", "-p", "world:=test_map", "-p", "start_x:=-3.0",
                     "-p", "start_y:=0.0", "-p", "start_yaw:=0.0", "-p", "cmd_timeout:=0.5",
                     "-p", "real_time_factor:=2.0")
    probe = Probe(ros)
    try:
        first = probe.spin_for_odoms(8, timeout=60.0)
        assert probe.spin_until(lambda: len(probe.scan) >= 5 and len(probe.clock) >= 5, 20.0)

        # --- messages, frames, stamps
        od = first[-1]
        assert (od.header.frame_id, od.child_frame_id) == ("odom", "base_link")
        sc = probe.scan[-1]
        assert sc.header.frame_id == "base_scan" and len(sc.ranges) == 180
        assert sc.angle_min == pytest.approx(-math.pi / 2, abs=1e-6)
        assert sc.angle_max == pytest.approx(math.pi / 2, abs=1e-6)
        assert sc.angle_increment == pytest.approx(math.pi / 179, abs=1e-7)
        assert (sc.range_min, sc.range_max) == pytest.approx((0.1, 7.0))
        r = np.asarray(sc.ranges)
        assert np.all(np.isinf(r) | ((r >= sc.range_min) & (r <= sc.range_max)))
        # facing +x from (-3, 0): the central box's face at x = -0.5 is 2.5 m ahead
        assert r[89] == pytest.approx(2.5 / math.cos(0.5 * sc.angle_increment), abs=0.01)
        ts = [_stamp(m) for m in probe.odom]
        assert np.allclose(np.diff(ts), DT, atol=1e-6), "odom stamps must advance by dt"
        odom_stamps = {round(t, 6) for t in ts}
        assert all(round(_stamp(s), 6) in odom_stamps for s in probe.scan[:-1]), "scan without its odom"
        clock = {round(t, 6) for t in probe.clock}
        # (the subscriptions may match at different moments: compare from the first clock on)
        later = [t for t in ts if min(probe.clock) <= t <= max(probe.clock)]
        assert len(later) >= 3 and all(round(t, 6) in clock for t in later), \
            "odom stamped with a time /clock never showed"
        assert _pose(od) == pytest.approx((-3.0, 0.0, 0.0), abs=1e-9)
        assert proc.wait_for_output("world 'test_map'", 5.0)

        # --- a forward command moves the robot straight along +x at the commanded speed
        probe.cmd = (0.3, 0.0)
        assert probe.spin_until(lambda: _pose(probe.odom[-1])[0] > -2.4, 60.0)
        moving = [m for m in probe.odom if m.twist.twist.linear.x == pytest.approx(0.3)]
        assert len(moving) >= 5
        for a, b in zip(moving, moving[1:]):
            if _stamp(b) - _stamp(a) == pytest.approx(DT, abs=1e-6):
                assert _pose(b)[0] - _pose(a)[0] == pytest.approx(0.3 * DT, abs=1e-9)
        x, y, yaw = _pose(probe.odom[-1])
        assert (y, yaw) == pytest.approx((0.0, 0.0), abs=1e-9)

        # --- turning in place: yaw grows, the position stays
        probe.cmd = (0.0, 0.5)
        assert probe.spin_until(lambda: _pose(probe.odom[-1])[2] > 0.6, 60.0)
        turning = [m for m in probe.odom
                   if m.twist.twist.linear.x == 0.0 and m.twist.twist.angular.z == pytest.approx(0.5)]
        assert len(turning) >= 5
        xy = [_pose(m)[:2] for m in turning]
        assert all(p == pytest.approx(xy[0], abs=1e-12) for p in xy)
        assert xy[0][1] == pytest.approx(0.0, abs=1e-9) and xy[0][0] > x - 1e-9
        yaws = [_pose(m)[2] for m in turning]
        assert np.all(np.diff(yaws) > 0)

        # --- stale: stop sending; within cmd_timeout of sim time the robot stops and stays
        probe.cmd = None
        t_last = _stamp(probe.odom[-1])
        assert probe.spin_until(lambda: probe.odom[-1].twist.twist.angular.z == 0.0, 30.0)
        t_stop = _stamp(probe.odom[-1])
        assert t_stop - t_last <= 0.5 + 1.0  # timeout plus delivery slack on a loaded machine
        stopped = _pose(probe.odom[-1])
        after = probe.spin_for_odoms(10)
        assert all(_pose(m) == pytest.approx(stopped, abs=1e-12) for m in after)
        assert all(m.twist.twist.linear.x == 0.0 and m.twist.twist.angular.z == 0.0 for m in after)

        # --- bad commands: NaN is rejected (the robot stays put), huge ones are clamped
        probe.cmd = (math.nan, 0.2)
        probe.spin_for_odoms(10)
        assert _pose(probe.odom[-1]) == pytest.approx(stopped, abs=1e-12)
        probe.cmd = (math.inf, -math.inf)
        probe.spin_for_odoms(5)
        assert _pose(probe.odom[-1]) == pytest.approx(stopped, abs=1e-12)
        probe.cmd = (1e9, -1e9)
        assert probe.spin_until(lambda: probe.odom[-1].twist.twist.linear.x == pytest.approx(0.5), 30.0)
        assert probe.odom[-1].twist.twist.angular.z == pytest.approx(-1.0)
        probe.cmd = None
        probe.spin_for_odoms(10)  # still publishing after all that
        assert proc.alive()
        assert proc.wait_for_output("cmd_vel rejected", 5.0) and proc.wait_for_output("cmd_vel clamped", 5.0)
        assert "Traceback" not in proc.output()

        # --- live parameters: cmd_timeout accepted, read-only and out-of-range refused with a reason
        res = _set_param(probe, "cmd_timeout", 2.0)
        assert res.successful, res.reason
        res = _set_param(probe, "world", "train")
        assert not res.successful and "read-only" in res.reason
        res = _set_param(probe, "real_time_factor", -1.0)
        assert not res.successful and "real_time_factor" in res.reason
        # the demo starts the sim nearly paused and speeds it up live: the timer is rebuilt
        res = _set_param(probe, "real_time_factor", 0.001)
        assert res.successful, res.reason
        res = _set_param(probe, "real_time_factor", 3.0)
        assert res.successful, res.reason
        probe.spin_for_odoms(5)

        # --- reset: back to the start pose, the clock keeps going forward
        t_before = max(probe.clock)
        reset = probe.node.create_client(Trigger, "/sim_node/reset")
        resp = probe.call(reset, Trigger.Request())
        assert resp.success and "episode 1" in resp.message
        n0 = len(probe.odom)
        assert probe.spin_until(lambda: len(probe.odom) > n0 and
                                _pose(probe.odom[-1]) == pytest.approx((-3.0, 0.0, 0.0), abs=1e-9), 30.0)
        # the episode restarted, time did not: the first odometry at the start pose is stamped
        # after every clock seen before the reset
        first = next(m for m in probe.odom[n0:] if _pose(m) == pytest.approx((-3.0, 0.0, 0.0), abs=1e-9))
        assert first.header.stamp.sec + first.header.stamp.nanosec * 1e-9 >= t_before - 1e-9

        # --- collision: drive into the central box; the move is undone and reported
        probe.cmd = (0.5, 0.0)
        assert probe.spin_until(lambda: any(probe.collision[-5:]), 90.0), "no collision reported"
        probe.cmd = None
        assert _pose(probe.odom[-1])[0] <= -0.7 + 1e-9  # robot front never past the face at x = -0.5
        assert proc.wait_for_output("collision at", 10.0)
        assert proc.alive()
        # Ctrl-C: a clean exit, no error on the way out
        assert proc.stop() == 0
        tail = proc.log_path.read_text(errors="replace")
        assert "Traceback" not in tail and "step failed" not in tail, tail[-2000:]
    finally:
        probe.close()


def test_params_file_and_overrides_take_effect_in_a_namespace(ros):
    params = ros.tmp / "sim.yaml"
    params.write_text("/**:\n  ros__parameters:\n    world: test_map_dynamic\n    seed: 5\n"
                      "    odom_frame: my_odom\n    laser_frame: my_laser\n    real_time_factor: 0.0\n")
    proc = ros.start("sim_node", "--ros-args", "-r", "__ns:=/robot2", "--params-file", str(params),
                     "-p", "base_frame:=my_base", "-p", "seed:=6")
    probe = Probe(ros, ns="/robot2")
    try:
        msgs = probe.spin_for_odoms(3, timeout=60.0)
        assert probe.spin_until(lambda: len(probe.scan) >= 1, 20.0)
        assert (msgs[0].header.frame_id, msgs[0].child_frame_id) == ("my_odom", "my_base")
        assert probe.scan[-1].header.frame_id == "my_laser"
        # the start pose is the one seed 6 (from -p, over the file's 5) draws in the dynamic world
        want = World(load_world("test_map_dynamic"), seed=6, block_on_collision=True)
        want.reset(seed=6)
        # no command is sent, so the robot stands at its start pose in every message
        assert all(_pose(m) == pytest.approx(want.pose, abs=1e-9) for m in msgs)
        assert proc.wait_for_output("world 'test_map_dynamic'", 10.0)
        assert "4 moving obstacles" in proc.output() and "seed 6" in proc.output()
        assert f"start ({want.pose[0]:.2f}, {want.pose[1]:.2f}, {want.pose[2]:.2f})" in proc.output()
        want.close()
        # real_time_factor 0: as fast as possible, sim time runs ahead of the wall clock
        # (/clock is its own topic: under load its subscription can match after odometry's)
        assert probe.spin_until(lambda: probe.clock, 20.0), "no /clock message"
        t0, s0 = time.monotonic(), max(probe.clock)
        probe.spin_until(lambda: False, 3.0)
        assert max(probe.clock) - s0 > 1.2 * (time.monotonic() - t0)
    finally:
        probe.close()


@pytest.mark.parametrize("body,field,value", [
    ("name: bad\narena: {x: [-5, 5], y: [-5, 5]}\nlaser: {beams: fifty}\n", "laser.beams", "'fifty'"),
    ("name: bad\narena: {x: [-5, 5], y: [-5, 5]}\nmoving_obstacles: {count: 2, speed_max: 0.9}\n",
     "moving_obstacles.speed_max", "0.9"),
])
def test_malformed_world_file_exits_2_naming_file_field_value(ros, body, field, value):
    path = ros.tmp / "broken_world.yaml"
    path.write_text(body)
    proc = ros.start("sim_node", "--ros-args", "-p", f"world:={path}")
    rc = proc.proc.wait(90)
    out = proc.output()
    assert rc == 2, out
    assert str(path) in out and field in out and value in out
    assert "Traceback" not in out
    errors = [ln for ln in out.splitlines() if "ERROR" in ln]
    assert len(errors) == 1, out


class TfProbe(Probe):
    """A :class:`Probe` that also records ``/tf`` and, once :meth:`listen_static` is called,
    ``/tf_static`` (transient-local: a late subscriber still gets it), with the built tf2_msgs."""

    def __init__(self, ros, ns: str = "", stamped: bool = False):
        from tf2_msgs.msg import TFMessage

        self.TFMessage = TFMessage
        super().__init__(ros, ns, stamped)
        self.tf: list = []
        self.tf_static: list = []
        self.node.create_subscription(TFMessage, qos.TF, lambda m: self.tf.extend(m.transforms), qos.TF_QOS)

    def listen_static(self):
        self.node.create_subscription(self.TFMessage, qos.TF_STATIC, lambda m: self.tf_static.extend(m.transforms),
                                      qos.TF_STATIC_QOS)


def test_tf_chain_exact_stamps_and_stamped_commands_in_a_namespace(ros):
    """/tf carries odom -> base_link with every odometry's stamp and pose, /tf_static (latched)
    base_link -> base_scan; frames carry the namespace; stamps are exact multiples of dt (no
    (N-1 s, 999999999 ns)); with enable_stamped_cmd_vel a TwistStamped drives the robot."""
    from gr_drl_ros.nodes.conversions import stamp_to_ns

    proc = ros.start("sim_node", "--ros-args", "-r", "__ns:=/robot1", "-p", "world:=test_map",
                     "-p", "start_x:=-3.0", "-p", "start_y:=0.0", "-p", "start_yaw:=0.0",
                     "-p", "odom_frame:=robot1/odom", "-p", "base_frame:=robot1/base_link",
                     "-p", "laser_frame:=robot1/base_scan", "-p", "enable_stamped_cmd_vel:=true",
                     "-p", "real_time_factor:=3.0")
    probe = TfProbe(ros, ns="/robot1", stamped=True)
    try:
        probe.spin_for_odoms(5, timeout=60.0)
        probe.listen_static()  # after the node has published it: transient-local must deliver it
        probe.cmd = (0.4, 0.3)
        assert probe.spin_until(lambda: _pose(probe.odom[-1])[0] > -2.5 and probe.tf_static, 60.0), \
            f"robot at {_pose(probe.odom[-1])}, {len(probe.tf_static)} static transforms\n{proc.output()}"
        probe.cmd = None
        probe.spin_for_odoms(3)
        assert "cmd_vel TwistStamped" in proc.output()

        # the chain robot1/odom -> robot1/base_link -> robot1/base_scan, nothing else
        parents = {t.child_frame_id: t.header.frame_id for t in probe.tf + probe.tf_static}
        assert parents == {"robot1/base_link": "robot1/odom", "robot1/base_scan": "robot1/base_link"}, parents
        (static,) = probe.tf_static
        tr = static.transform
        assert (tr.translation.x, tr.translation.y, tr.translation.z) == (0.0, 0.0, 0.0)
        assert (tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w) == (0.0, 0.0, 0.0, 1.0)
        # the static transform carries the stamp of the first odom and scan the node published
        # (sim time 0), the dynamic ones exactly the stamp and pose of each odometry
        assert stamp_to_ns(static.header.stamp) == 0
        odom_by_ns = {stamp_to_ns(m.header.stamp): m for m in probe.odom}
        tf_by_ns = {stamp_to_ns(t.header.stamp): t for t in probe.tf}
        common = sorted(set(odom_by_ns) & set(tf_by_ns))
        assert len(common) >= 0.9 * len(odom_by_ns) and len(common) >= 10, (len(common), len(odom_by_ns))
        for ns in common:
            od, t = odom_by_ns[ns], tf_by_ns[ns]
            p, q = od.pose.pose.position, od.pose.pose.orientation
            assert (t.transform.translation.x, t.transform.translation.y) == (p.x, p.y)
            r = t.transform.rotation
            assert (r.x, r.y, r.z, r.w) == (q.x, q.y, q.z, q.w)
        moved = [ns for ns in common if odom_by_ns[ns].twist.twist.linear.x == pytest.approx(0.4)]
        assert len(moved) >= 5, "the TwistStamped commands did not drive the robot"
        # exact stamps: every odom, scan and transform stamp is a whole number of 0.1 s steps
        stamps = [m.header.stamp for m in probe.odom + probe.scan] + [t.header.stamp for t in probe.tf]
        assert all(0 <= s.nanosec < 1_000_000_000 for s in stamps)
        off_grid = [(s.sec, s.nanosec) for s in stamps if s.nanosec % 100_000_000]
        assert not off_grid, f"stamps off the 0.1 s grid: {off_grid[:5]}"
        # (scan and odom subscriptions match separately, so scans from before the first odometry
        # received are not compared)
        scan_ns = {stamp_to_ns(s.header.stamp) for s in probe.scan} - set(range(0, min(odom_by_ns), 100_000_000))
        assert scan_ns <= set(odom_by_ns) | {max(odom_by_ns) + 100_000_000}, "a scan stamp no odometry has"
        assert proc.stop() == 0
        assert "Traceback" not in proc.log_path.read_text(errors="replace")
    finally:
        probe.close()
