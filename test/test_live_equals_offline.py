"""``evaluate bag`` equals the live ``goal_estimate`` of the same run, when commands race their scans.

Over DDS (loopback, own domain id): the test is the robot (odometry and a scan per step) and a
zero-latency controller (a node that answers each odometry with a command at once, in its
callback, so the command races the scan of its step to every subscriber); ``recognizer_node``
recognises live and ``record_bag`` records everything, both as their own processes. Offline
recognition of the bag then gives every live estimate to 1e-6, because both pair by stamp
through the same :class:`gr_drl_ros.core.bookkeeping.Bookkeeper` whatever order each process
received the messages in.
"""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState, LaserScan

from gr_drl_ros.bags import io as bag_io
from gr_drl_ros.core.bookkeeping import stamp_ns
from gr_drl_ros.core.recognizer import RecognizerConfig
from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.core.td3 import TD3, TD3Config, load_policy
from gr_drl_ros.evaluation import bag as bag_eval
from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.conversions import yaw_to_quaternion
from ros_helpers import spin_until

STEPS = 80
DT = 0.1
GOAL = (4.0, -1.4)  # the test map's G3


class Robot:
    """Odometry and scans of a unicycle driven by the commands it receives."""

    def __init__(self, node):
        self.odom = node.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
        self.scan = node.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
        self.pose = [-4.0, 0.0, 0.0]
        self.rng = np.random.default_rng(7)

    def publish_odom(self, t_ns: int) -> None:
        o = Odometry()
        o.header.stamp.sec, o.header.stamp.nanosec = divmod(t_ns, 10**9)
        o.header.frame_id, o.child_frame_id = "odom", "base_link"
        o.pose.pose.position.x, o.pose.pose.position.y = self.pose[0], self.pose[1]
        q = o.pose.pose.orientation
        q.x, q.y, q.z, q.w = yaw_to_quaternion(self.pose[2])
        self.odom.publish(o)

    def publish_scan(self, t_ns: int) -> None:
        s = LaserScan()
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(t_ns, 10**9)
        s.header.frame_id = "base_scan"
        s.angle_min, s.angle_max, s.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 179
        s.range_min, s.range_max = 0.1, 7.0
        s.ranges = self.rng.uniform(0.5, 6.5, 180).tolist()
        self.scan.publish(s)

    def drive(self, v: float, w: float) -> None:
        x, y, yaw = self.pose
        self.pose = [x + v * math.cos(yaw) * DT, y + v * math.sin(yaw) * DT, yaw + w * DT]


class ZeroLatencyController:
    """Answers each odometry with a command toward GOAL, in the odometry callback."""

    def __init__(self, ros):
        self.node = rclpy.create_node("zero_latency_controller", context=ros.context)
        self.pub = self.node.create_publisher(Twist, qos.CMD_VEL, qos.RELIABLE_QOS)
        self.node.create_subscription(Odometry, qos.ODOM, self._on_odom, qos.RELIABLE_QOS)
        self.sent: list[tuple[float, float]] = []

    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        err = math.atan2(GOAL[1] - p.y, GOAL[0] - p.x) - yaw
        err = math.atan2(math.sin(err), math.cos(err))
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = 0.4, max(-1.0, min(1.0, 1.5 * err))
        self.pub.publish(cmd)
        self.sent.append((cmd.linear.x, cmd.angular.z))


def _metadata_count(bag) -> int:
    try:
        return bag_io.open_bag(bag).message_count
    except Exception:
        return -1


def test_evaluate_bag_equals_live_goal_estimate_with_a_zero_latency_controller(ros, tmp_path):
    model = tmp_path / "model.pt"
    TD3(StateSpec(), TD3Config(hidden1=64, hidden2=48), seed=11).save(model)
    rec = ros.start("recognizer_node", "--ros-args", "-p", f"model:={model}")
    out = tmp_path / "run"
    recorder = ros.start("record_bag", "-o", str(out), "odom", "scan", "cmd_vel", "goal_estimate")
    world = rclpy.create_node("robot", context=ros.context)
    robot = Robot(world)
    ctl = ZeroLatencyController(ros)
    est: list[JointState] = []
    world.create_subscription(JointState, qos.GOAL_ESTIMATE, est.append, qos.RELIABLE_QOS)
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(world)
    ex.add_node(ctl.node)
    try:
        # recogniser, recorder and controller on every input; the recorder on goal_estimate
        assert spin_until(None, lambda: robot.odom.get_subscription_count() >= 3
                          and robot.scan.get_subscription_count() >= 2 and ctl.pub.get_subscription_count() >= 2
                          and world.count_subscribers(qos.GOAL_ESTIMATE) >= 2
                          and world.count_publishers(qos.GOAL_ESTIMATE) >= 1, 60, executor=ex), \
            (rec.output()[-1500:], recorder.output()[-1500:])

        def step(t_ns: int) -> None:
            n = len(ctl.sent)
            robot.publish_odom(t_ns)
            assert spin_until(None, lambda: len(ctl.sent) > n, 10, executor=ex), "the controller did not answer"
            robot.publish_scan(t_ns)  # right after the command: the two race to every subscriber
            robot.drive(*ctl.sent[-1])
            spin_until(None, lambda: False, 0.05, executor=ex)

        # discovery is not symmetric: prime far in the future until estimates come back, then
        # the run (its first step goes back in time, which restarts the live and offline observer)
        t_prime = 10_000 * 10**9
        deadline = time.time() + 30
        while not est and time.time() < deadline:
            step(t_prime)
            t_prime += 10**8
        assert est, rec.output()[-1500:]
        for _ in range(10):  # a second of priming: every process matched to every other
            step(t_prime)
            t_prime += 10**8
        t0 = 10**9
        stamps = [t0 + k * 10**8 for k in range(STEPS)]
        for t in stamps:
            step(t)
        live = lambda: [e for e in est if stamp_ns(e.header.stamp.sec, e.header.stamp.nanosec) in stamps]  # noqa
        assert spin_until(None, lambda: len(live()) == STEPS, 30, executor=ex), (len(live()), rec.output()[-2000:])
        n_est = len(est)
        # the recorder has it all when its bag holds every estimate we saw
        deadline = time.time() + 30
        while time.time() < deadline and len([1 for m in _recorded_estimates(out)]) < n_est:
            spin_until(None, lambda: False, 0.5, executor=ex)
    finally:
        ex.shutdown()
        ctl.node.destroy_node()
        world.destroy_node()
    assert recorder.stop(signal.SIGINT) == 0, recorder.output()[-1500:]
    assert "Traceback" not in rec.output()

    data = bag_eval.read_bag_data(out)
    # the race is in the recording: some commands were received before the scans of their steps
    k = data.kinds.tolist()
    races = sum(1 for a, b, c in zip(k, k[1:], k[2:]) if (a, b, c) == (0, 2, 1))
    assert races > 0, "no command overtook its scan in this run"
    goals, ids = bag_eval.node_goals(None, data)
    ev = bag_eval.evaluate_data(data, load_policy(model), RecognizerConfig(), world_goals=goals, world_ids=ids)
    row_of = {int(s): r for r, s in enumerate(ev.stamps.tolist()) if ev.delivered[r]}
    worst = 0.0
    for e in live():
        s = stamp_ns(e.header.stamp.sec, e.header.stamp.nanosec)
        assert s in row_of, (f"no offline observation for the live estimate at {s} ns", ev.problems)
        r = row_of[s]
        assert list(e.name) == ev.goal_ids[r]
        worst = max(worst, float(np.max(np.abs(np.asarray(e.position) - ev.posteriors[r]))))
    assert worst <= 1e-6, worst
    # the bag's own goal_estimate of the run says the same (the priming steps before it may
    # differ: a process can miss the first messages of a publisher it has just matched)
    recorded = [e for e in data.estimates if e["stamp_ns"] in set(stamps)]
    assert len(recorded) == STEPS
    assert max(float(np.max(np.abs(e["p"] - ev.posteriors[row_of[e["stamp_ns"]]]))) for e in recorded) <= 1e-6


def _recorded_estimates(bag):
    try:
        return list(bag_io.open_bag(bag).messages(["/goal_estimate"]))
    except Exception:
        return []
