"""navigator_node as its own process over DDS (loopback, own domain id).

- with the test process standing in for the simulator: the command is the actor's on the
  state built from what was published, a goal on the topic takes over, bad input gives a
  zero command and a warning and the node goes on, the true goal is published latched;
- with ``sim_node`` (the shipped model): the robot reaches the goal, and a goal sent on the
  topic mid-run is followed;
- a corrupt or mismatched model: one clear message, exit code 2, no traceback.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.conversions import scan_ranges, yaw_to_quaternion
from gr_drl_ros.training.nav_env import spec_for
from gr_drl_ros.core.navigator import NavGoal, compute_command, load_for
from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.core.td3 import TD3, TD3Config
from ros_helpers import spin_until
from sim_bridge.world_config import load_world

TEST_MAP = load_world("test_map")


@pytest.fixture
def small_model(tmp_path):
    path = tmp_path / "small.pt"
    TD3(spec_for(TEST_MAP), TD3Config(hidden1=32, hidden2=32), seed=4).save(path)
    return path


class FakeSim:
    """The test process as the simulator: publishes odom + scan, collects cmd_vel and the true goal."""

    def __init__(self, ros):
        import rclpy
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String

        self.Odometry, self.LaserScan, self.PoseStamped = Odometry, LaserScan, PoseStamped
        self.node = rclpy.create_node("fake_sim", context=ros.context)
        self.ex = SingleThreadedExecutor(context=ros.context)
        self.ex.add_node(self.node)
        self.odom_pub = self.node.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
        self.scan_pub = self.node.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
        self.goal_pub = self.node.create_publisher(PoseStamped, qos.NAV_GOAL, qos.RELIABLE_QOS)
        self.cmds: list = []
        self.true_goal = None
        self.true_goal_name = None
        self.node.create_subscription(Twist, qos.CMD_VEL, lambda m: self.cmds.append((m.linear.x, m.angular.z)),
                                      qos.RELIABLE_QOS)
        self.node.create_subscription(PoseStamped, qos.TRUE_GOAL, self._on_goal, qos.LATCHED_QOS)
        self.node.create_subscription(String, qos.TRUE_GOAL_NAME, self._on_name, qos.LATCHED_QOS)

    def _on_goal(self, m):
        self.true_goal = (m.pose.position.x, m.pose.position.y, m.header.frame_id)

    def _on_name(self, m):
        self.true_goal_name = m.data

    def spin_until(self, pred, timeout: float) -> bool:
        return spin_until(self.node, pred, timeout, executor=self.ex)

    def wait_connected(self, timeout: float = 60.0) -> bool:
        return self.spin_until(lambda: self.odom_pub.get_subscription_count() > 0
                               and self.scan_pub.get_subscription_count() > 0
                               and self.goal_pub.get_subscription_count() > 0
                               and self.node.count_publishers(qos.CMD_VEL) > 0, timeout)

    def observe(self, t: float, pose, ranges) -> tuple[float, float]:
        """Publish one step's odom and scan (same stamp) and return the command it answers."""
        odom = self.Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = int(t), int(round((t - int(t)) * 1e9))
        odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(pose[0]), float(pose[1])
        q = yaw_to_quaternion(pose[2]) if math.isfinite(pose[2]) else (0.0, 0.0, math.nan, 1.0)
        (odom.pose.pose.orientation.x, odom.pose.pose.orientation.y,
         odom.pose.pose.orientation.z, odom.pose.pose.orientation.w) = q
        scan = self.LaserScan()
        scan.header.stamp = odom.header.stamp
        scan.header.frame_id = "base_link"
        scan.angle_min, scan.angle_max = -math.pi / 2, math.pi / 2
        scan.range_min, scan.range_max = 0.1, 7.0
        scan.ranges = [float(r) for r in ranges]
        n = len(self.cmds)
        for _ in range(5):  # scan is best effort: resend if it got lost
            self.odom_pub.publish(odom)
            self.scan_pub.publish(scan)
            if self.spin_until(lambda: len(self.cmds) > n, 10.0):
                return self.cmds[n]
        raise AssertionError(f"no cmd_vel for the observation at t={t}")

    def send_goal(self, x: float, y: float) -> None:
        g = self.PoseStamped()
        g.header.frame_id = "odom"
        g.pose.position.x, g.pose.position.y = x, y
        g.pose.orientation.w = 1.0
        self.goal_pub.publish(g)


def _ranges(seed: int) -> np.ndarray:
    r = np.random.default_rng(seed).uniform(0.3, 6.5, 180).astype(np.float32)
    r[::17] = np.inf
    return r


def _as_received(r: np.ndarray) -> np.ndarray:
    """The ranges as the node sees them (float32 on the wire, out-of-range -> inf)."""
    class M:
        ranges = np.asarray(r, dtype=np.float32)
        range_min, range_max = 0.1, 7.0
    return scan_ranges(M)


def test_node_drives_with_the_actor_follows_goal_topic_and_survives_bad_input(ros, small_model):
    policy = load_for(small_model)
    node = ros.start("navigator_node", "--ros-args", "-p", f"model:={small_model}", "-p", "world:=test_map",
                     "-p", "goal_name:=G2")
    sim = FakeSim(ros)
    try:
        assert sim.wait_connected(), node.output()
        assert sim.spin_until(lambda: sim.true_goal_name == "G2" and sim.true_goal is not None, 30.0), node.output()
        g2 = TEST_MAP.goal_by_name("G2")
        assert sim.true_goal == pytest.approx((g2.x, g2.y, "odom"))

        prev = (0.0, 0.0)
        goal = NavGoal("G2", g2.x, g2.y)
        poses = [(-3.9, 0.2, 0.1), (-3.85, 0.21, 0.15), (-3.8, 0.25, 0.2)]
        for k, pose in enumerate(poses):
            r = _ranges(k)
            got = sim.observe(1.0 + 0.1 * k, pose, r)
            want = compute_command(policy, pose, _as_received(r), prev, goal, 0.3)
            assert got == pytest.approx((want.v, want.omega), abs=1e-5), (k, got, want)
            prev = got

        # a new goal on the topic: followed from the next step; its name is found in the world
        g4 = TEST_MAP.goal_by_name("G4")
        sim.send_goal(g4.x, g4.y)
        assert sim.spin_until(lambda: sim.true_goal_name == "G4", 30.0), node.output()
        pose, r = (-3.7, 0.3, 0.2), _ranges(9)
        got = sim.observe(1.5, pose, r)
        want = compute_command(policy, pose, _as_received(r), prev, NavGoal("G4", g4.x, g4.y), 0.3)
        assert got == pytest.approx((want.v, want.omega), abs=1e-5)

        # bad input: zero command, a warning naming the problem, and the node goes on
        assert sim.observe(1.6, (math.nan, 0.3, 0.2), r) == (0.0, 0.0)
        assert node.wait_for_output("pose must be 3 finite numbers", 20.0), node.output()
        # (warnings are throttled: keep sending until this one shows)
        t, deadline = 1.7, time.time() + 30.0
        while "scan has 90 ranges" not in node.output() and time.time() < deadline:
            assert sim.observe(t, pose, np.full(90, 2.0, np.float32)) == (0.0, 0.0)
            t += 0.1
            sim.spin_until(lambda: False, 0.2)
        assert "scan has 90 ranges, the model expects 180" in node.output()
        t += 0.1
        got = sim.observe(t, pose, r)
        want = compute_command(policy, pose, _as_received(r), (0.0, 0.0), NavGoal("G4", g4.x, g4.y), 0.3)
        assert got == pytest.approx((want.v, want.omega), abs=1e-5)

        # at the goal: one zero twist and one log line
        assert sim.observe(t + 0.1, (g4.x + 0.1, g4.y, 0.0), r) == (0.0, 0.0)
        assert node.wait_for_output("goal G4 reached", 20.0), node.output()

        # a new goal by parameter, live; a bad one and a read-only one are refused with a reason
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(sim.node, "navigator_node")
        assert sim.spin_until(client.services_are_ready, 30.0)

        def set_param(name, value):
            fut = client.set_parameters([Parameter(name, value=value)])
            assert sim.spin_until(fut.done, 30.0)
            return fut.result().results[0]

        assert set_param("goal_name", "G5").successful
        assert sim.spin_until(lambda: sim.true_goal_name == "G5", 30.0), node.output()
        g5 = TEST_MAP.goal_by_name("G5")
        pose = (g4.x + 0.1, g4.y, 0.0)
        got = sim.observe(t + 0.2, pose, r)
        want = compute_command(policy, pose, _as_received(r), (0.0, 0.0), NavGoal("G5", g5.x, g5.y), 0.3)
        assert got == pytest.approx((want.v, want.omega), abs=1e-5)
        bad = set_param("goal_name", "G9")
        assert not bad.successful and "is not a goal of world 'test_map'" in bad.reason
        ro = set_param("model", "other.pt")
        assert not ro.successful
        assert node.alive()
    finally:
        sim.node.destroy_node()
    assert node.stop() == 0, node.log_path.read_text()
    assert "Traceback" not in node.log_path.read_text()


@pytest.mark.parametrize("kind", ["corrupt", "mismatched", "missing"])
def test_bad_model_exits_2_with_one_clear_message(ros, tmp_path, kind):
    path = tmp_path / f"{kind}.pt"
    if kind == "corrupt":
        path.write_bytes(b"\x80\x02not a torch file" * 50)
        expect = f"model file {path} is not a readable checkpoint"
    elif kind == "mismatched":
        TD3(StateSpec(beams=90), TD3Config(hidden1=16, hidden2=16)).save(path)
        expect = f"model file {path} does not fit this robot/laser (beams: model 90, world 180)"
    else:
        expect = f"model file not found: '{path}'"
    node = ros.start("navigator_node", "--ros-args", "-p", f"model:={path}", "-p", "world:=test_map",
                     "-p", "goal_name:=G1")
    node.proc.wait(120)
    out = node.output()
    assert node.proc.returncode == 2, out
    assert f"navigator_node: error: {expect}" in out
    assert "Traceback" not in out


class Watcher:
    """The test process watching the robot: odom and the navigator's true goal."""

    def __init__(self, ros):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from gr_drl_ros.nodes.conversions import odom_pose

        self.node = rclpy.create_node("watcher", context=ros.context)
        self.ex = SingleThreadedExecutor(context=ros.context)
        self.ex.add_node(self.node)
        self.pose = None
        self.path: list = []
        self.true_goal_name = None
        self.goal_pub = self.node.create_publisher(PoseStamped, qos.NAV_GOAL, qos.RELIABLE_QOS)
        self.PoseStamped = PoseStamped

        def on_odom(m):
            self.pose = odom_pose(m)
            self.path.append(self.pose)

        self.node.create_subscription(Odometry, qos.ODOM, on_odom, qos.RELIABLE_QOS)
        self.node.create_subscription(String, qos.TRUE_GOAL_NAME,
                                      lambda m: setattr(self, "true_goal_name", m.data), qos.LATCHED_QOS)

    def spin_until(self, pred, timeout: float) -> bool:
        return spin_until(self.node, pred, timeout, executor=self.ex)

    def dist(self, g) -> float:
        return math.inf if self.pose is None else math.hypot(self.pose[0] - g.x, self.pose[1] - g.y)


def _sim_and_navigator(ros, goal: str, seed: int):
    sim = ros.start("sim_node", "--ros-args", "-p", "world:=test_map", "-p", f"seed:={seed}",
                    "-p", "real_time_factor:=3.0")
    # no model parameter: the node's default is the shipped model (paths.default_model())
    nav = ros.start("navigator_node", "--ros-args", "-p", "world:=test_map", "-p", f"goal_name:={goal}", "-p", "use_sim_time:=true")
    return sim, nav


def test_shipped_model_drives_sim_node_to_the_goal(ros):
    sim, nav = _sim_and_navigator(ros, "G3", seed=1)
    w = Watcher(ros)
    g3 = TEST_MAP.goal_by_name("G3")
    try:
        ok = w.spin_until(lambda: w.dist(g3) < TEST_MAP.goal_tolerance, 150.0)
        assert ok, f"robot at {w.pose}, {w.dist(g3):.2f} m from G3\n{nav.output()}\n{sim.output()}"
        assert nav.wait_for_output("goal G3 reached", 30.0), nav.output()
        assert w.true_goal_name == "G3"
        # stopped there: once the zero command is in (a command or two may still be in flight
        # at the time of the log line), the pose stays put while the sim keeps stepping
        n = len(w.path)
        assert w.spin_until(lambda: len(w.path) > n + 5, 60.0)
        n, here = len(w.path), w.pose
        assert w.spin_until(lambda: len(w.path) > n + 20, 60.0)
        assert w.dist(g3) < TEST_MAP.goal_tolerance + 0.15
        assert math.hypot(w.pose[0] - here[0], w.pose[1] - here[1]) < 1e-6
    finally:
        w.node.destroy_node()
    assert nav.alive() and sim.alive()


def test_goal_sent_on_the_topic_mid_run_is_followed(ros):
    sim, nav = _sim_and_navigator(ros, "G1", seed=2)
    w = Watcher(ros)
    g1, g4 = TEST_MAP.goal_by_name("G1"), TEST_MAP.goal_by_name("G4")
    try:
        assert w.spin_until(lambda: w.true_goal_name == "G1" and len(w.path) > 1
                            and math.hypot(w.pose[0] - w.path[0][0], w.pose[1] - w.path[0][1]) > 1.0, 240.0), \
            f"the robot did not start towards G1: {w.pose}\n{nav.output()}"
        msg = w.PoseStamped()
        msg.header.frame_id = "odom"
        msg.pose.position.x, msg.pose.position.y = g4.x, g4.y
        msg.pose.orientation.w = 1.0
        w.goal_pub.publish(msg)
        assert w.spin_until(lambda: w.true_goal_name == "G4", 30.0), nav.output()
        ok = w.spin_until(lambda: w.dist(g4) < TEST_MAP.goal_tolerance, 150.0)
        assert ok, f"robot at {w.pose}, {w.dist(g4):.2f} m from G4\n{nav.output()}"
        assert min(math.hypot(x - g1.x, y - g1.y) for x, y, _ in w.path) > TEST_MAP.goal_tolerance
        assert nav.wait_for_output("goal G4 reached", 30.0), nav.output()
    finally:
        w.node.destroy_node()


def test_a_zoo_agent_drives_sim_node_to_the_goal_round_a_moving_obstacle_map(ros):
    """``agent:=planner``: the evaluation's grid planner drives the simulated robot over DDS,
    planning on the world file's map, to its goal, and stops there."""
    sim = ros.start("sim_node", "--ros-args", "-p", "world:=test_map_dynamic", "-p", "seed:=3",
                    "-p", "real_time_factor:=3.0")
    nav = ros.start("navigator_node", "--ros-args", "-p", "world:=test_map_dynamic", "-p", "goal_name:=G2",
                    "-p", "agent:=planner:speed=0.45", "-p", "use_sim_time:=true")
    w = Watcher(ros)
    g2 = TEST_MAP.goal_by_name("G2")
    try:
        assert nav.wait_for_output("agent planner:speed=0.45 (seed 0)", 60.0), nav.output()
        ok = w.spin_until(lambda: w.dist(g2) < TEST_MAP.goal_tolerance, 150.0)
        assert ok, f"robot at {w.pose}, {w.dist(g2):.2f} m from G2\n{nav.output()}\n{sim.output()}"
        assert nav.wait_for_output("goal G2 reached", 30.0), nav.output()
        assert w.true_goal_name == "G2"
        assert "model " not in nav.output()  # no TD3 model was loaded
    finally:
        w.node.destroy_node()
    assert nav.alive() and sim.alive()


@pytest.mark.parametrize("args, expect", [
    (["-p", "world:=test_map", "-p", "agent:=self"], "the navigator drives with one of planner, dwa, teleop"),
    (["-p", "world:=test_map", "-p", "agent:=planner:speed=fast"], "speed='fast' is not a valid float"),
    (["-p", "world:=''", "-p", "agent:=dwa"], "agent 'dwa' needs the 'world' parameter"),
    (["-p", "goal_tolerance:=9.0"], "bad parameter: Invalid parameter value (9.0)"),
    (["-p", "goal_x:=4", "-p", "goal_y:=1"], "bad parameter: Trying to set parameter 'goal_x' to '4'"),
    (["-p", "world:=''", "-p", "goal_name:=G2"], "goal_name 'G2' needs the 'world' parameter"),
    (["-p", "world:=test_map", "-p", "goal_x:=1.0"], "goal_x and goal_y must be set together"),
    (["-p", "world:=no_such_world"], "world file not found"),
])
def test_bad_parameters_exit_2_with_one_clear_message(ros, small_model, args, expect):
    node = ros.start("navigator_node", "--ros-args", "-p", f"model:={small_model}", *args)
    node.proc.wait(120)
    out = node.output()
    assert node.proc.returncode == 2, out
    assert "navigator_node: error: " in out and expect in out, out
    assert "Traceback" not in out


def test_stamped_commands_carry_the_stamp_of_the_scan_they_answer(ros):
    """enable_stamped_cmd_vel on navigator and simulator: the robot drives on TwistStamped, and
    every command is stamped with the stamp of a scan (the observation it acts on), exactly, in
    the odometry's child frame."""
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import LaserScan

    from gr_drl_ros.nodes.conversions import stamp_to_ns

    stamped = ["-p", "enable_stamped_cmd_vel:=true"]
    sim = ros.start("sim_node", "--ros-args", "-p", "world:=test_map", "-p", "seed:=1",
                    "-p", "real_time_factor:=3.0", *stamped)
    nav = ros.start("navigator_node", "--ros-args", "-p", "world:=test_map", "-p", "goal_name:=G3",
                    "-p", "use_sim_time:=true", *stamped)
    node = rclpy.create_node("stamped_probe", context=ros.context)
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(node)
    cmds: list = []
    scans: set[int] = set()
    node.create_subscription(TwistStamped, qos.CMD_VEL, cmds.append, qos.RELIABLE_QOS)
    node.create_subscription(LaserScan, qos.SCAN, lambda m: scans.add(stamp_to_ns(m.header.stamp)), qos.SENSOR_QOS)
    # the commands since the probe hears the scans (its scan subscription may be matched after
    # the navigator's, on a loaded machine after the first commands)
    def since_first_scan() -> list[int]:
        return [t for t in (stamp_to_ns(c.header.stamp) for c in cmds) if scans and t >= min(scans)]

    try:
        ok = spin_until(node, lambda: sum(c.twist.linear.x > 0.05 for c in cmds) >= 20
                        and len(since_first_scan()) >= 20, 150.0, executor=ex)
        assert ok, f"{len(cmds)} stamped commands, {len(scans)} scans\n{nav.output()[-2000:]}\n{sim.output()[-2000:]}"
        assert "cmd_vel TwistStamped" in nav.output() and "cmd_vel TwistStamped" in sim.output()
        cmd_ns = [stamp_to_ns(c.header.stamp) for c in cmds]
        assert all(c.header.frame_id == "base_link" for c in cmds), {c.header.frame_id for c in cmds}
        # (the probe's best-effort scan subscription may miss a scan the navigator got)
        seen = [t for t in since_first_scan() if t in scans]
        assert len(seen) >= 0.8 * len(since_first_scan()), (len(seen), len(since_first_scan()))
        assert all(t % 100_000_000 == 0 for t in cmd_ns), "a command stamp off the 0.1 s step grid"
        assert cmd_ns == sorted(cmd_ns) and len(set(cmd_ns)) == len(cmd_ns), "one command per observation"
    finally:
        ex.remove_node(node)
        node.destroy_node()
    assert nav.stop() == 0 and sim.stop() == 0
