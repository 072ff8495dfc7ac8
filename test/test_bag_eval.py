"""Offline recognition over bags (gr_drl_ros/evaluation/bag.py): decoding, pairing, the recogniser's
time rules, equality with the online recogniser, the CLI and its errors on bad bags."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gr_drl_ros import paths

from gr_drl_ros.evaluation import bag as bag_eval

from gr_drl_ros.bags import io as bag_io

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    """A real (untrained) checkpoint for the test map's robot and laser."""
    from gr_drl_ros.training.nav_env import spec_for
    from gr_drl_ros.core.td3 import TD3, TD3Config
    from sim_bridge.world_config import load_world

    path = tmp_path_factory.mktemp("model") / "small.pt"
    TD3(spec_for(load_world("test_map")), TD3Config(hidden1=32, hidden2=32), seed=3).save(path)
    return path


# ---- messages as rclpy serialises them


def _odom(t: float, x: float, y: float, yaw: float, frame="odom", child="base_link") -> bytes:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from gr_drl_ros.nodes.conversions import sec_to_stamp, yaw_to_quaternion

    m = Odometry()
    sec_to_stamp(t, m.header.stamp)
    m.header.frame_id, m.child_frame_id = frame, child
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    q = yaw_to_quaternion(yaw)
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    return serialize_message(m)


def _scan(t: float, ranges, frame="base_scan", rmin=0.1, rmax=7.0) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import LaserScan

    from gr_drl_ros.nodes.conversions import sec_to_stamp

    m = LaserScan()
    sec_to_stamp(t, m.header.stamp)
    m.header.frame_id, m.range_min, m.range_max = frame, rmin, rmax
    m.angle_min, m.angle_max = -math.pi / 2, math.pi / 2
    m.ranges = [float(r) for r in ranges]
    return serialize_message(m)


def _twist(v: float, w: float) -> bytes:
    from geometry_msgs.msg import Twist
    from rclpy.serialization import serialize_message

    m = Twist()
    m.linear.x, m.angular.z = v, w
    return serialize_message(m)


def test_topic_names_are_the_nodes_names():
    from gr_drl_ros.nodes import qos

    assert qos.ODOM is bag_eval.ODOM and qos.CMD_VEL is bag_eval.CMD_VEL and qos.SCAN == "scan"
    assert bag_eval.REQUIRED == ("odom", "scan", "cmd_vel")


def test_laser_rows_treat_every_odd_reading_and_bound_as_the_node_does():
    """The decoder's two-comparison range test against the node's rule (REP 117: non-finite,
    below range_min or above range_max -> inf), for NaN, infinite and huge readings and bounds,
    rows at every byte alignment."""
    from gr_drl_ros.bags import cdr

    rng = np.random.default_rng(1)
    n, count = 3000, 17
    odd = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 0.5, 1.0, 2.0, 3.5, 1e38, -1e38, 7.0], np.float32)
    rows = rng.choice(odd, size=(n, count)).astype(np.float32)
    gaps = rng.integers(0, 9, n)
    starts = np.cumsum(4 * count + gaps) - (4 * count + gaps) + 5
    buf = np.zeros(int(starts[-1]) + 4 * count + 64, np.uint8)
    for i in range(n):
        buf[starts[i]:starts[i] + 4 * count] = rows[i].view(np.uint8)
    rmin, rmax = rng.choice(odd, n).astype(np.float32), rng.choice(odd, n).astype(np.float32)
    got = cdr._scan_rows(buf, starts, count, rmin, rmax)
    with np.errstate(invalid="ignore"):
        want = np.stack([cdr._no_return(rows[i].astype(np.float64), rmin[i], rmax[i]) for i in range(n)])
    assert np.array_equal(got, want) and np.isinf(got).any() and np.isfinite(got).any()


def test_vectorised_decoders_equal_rclpy():
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState, LaserScan

    from gr_drl_ros.bags import cdr
    from gr_drl_ros.nodes.conversions import odom_pose, scan_ranges

    def ns(stamp):
        return stamp.sec * 10**9 + stamp.nanosec  # exact integer ns

    rng = np.random.default_rng(1)
    frames = ["odom", "o", "map_frame_long", "abc", ""]  # string lengths change the offsets
    odoms = [_odom(rng.uniform(0, 1e4), *rng.uniform(-9, 9, 2), rng.uniform(-math.pi, math.pi),
                   frame=frames[i % 5], child=frames[(i + 1) % 5]) for i in range(40)]
    odoms.append(odoms[0][:30])  # a short message: the fallback reader says what is wrong
    with pytest.raises(Exception):
        cdr.decode_odoms(odoms)
    odoms.pop()
    t, poses = cdr.decode_odoms(odoms)
    for i, d in enumerate(odoms):
        m = deserialize_message(d, Odometry)
        assert t[i] == ns(m.header.stamp)
        assert poses[i] == pytest.approx(odom_pose(m), abs=1e-12)
    scans = []
    for i in range(30):
        r = rng.uniform(0.0, 8.0, 180 if i % 5 else 90)
        r[::17] = np.inf
        r[::23] = np.nan
        scans.append(_scan(float(i), r, frame=frames[i % 5]))
    t, ranges = cdr.decode_scans(scans)
    for i, d in enumerate(scans):
        m = deserialize_message(d, LaserScan)
        assert t[i] == ns(m.header.stamp)
        np.testing.assert_array_equal(ranges[i], scan_ranges(m))
    cmds = [_twist(*rng.uniform(-1, 1, 2)) for _ in range(20)]
    got = cdr.decode_twists(cmds)
    for i, d in enumerate(cmds):
        m = deserialize_message(d, Twist)
        assert tuple(got[i]) == (m.linear.x, m.angular.z)
    stamped = []
    for i in range(20):
        m = TwistStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
        m.header.frame_id = frames[i % 5]
        m.twist.linear.x, m.twist.angular.z = rng.uniform(-1, 1, 2)
        stamped.append(serialize_message(m))
    t, got = cdr.decode_twist_stampeds(stamped)
    for i, d in enumerate(stamped):
        m = deserialize_message(d, TwistStamped)
        assert t[i] == ns(m.header.stamp) and tuple(got[i]) == (m.twist.linear.x, m.twist.angular.z)
    for i in range(10):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = i, 999_999_999 - i
        m.header.frame_id = frames[i % 5]
        m.name = [f"G{k}" * (k + 1) for k in range(i % 4)]
        m.position = rng.uniform(0, 1, i % 4).tolist()
        m.velocity = rng.uniform(0, 1, i % 3).tolist()
        stamp, names, pos = cdr.decode_joint_state(serialize_message(m))
        assert (stamp, names, pos.tolist()) == (ns(m.header.stamp), list(m.name), list(m.position))


def _drive_bag(path: Path, steps: int = 80, goal_switch: bool = False, loop: bool = False,
               cmd_before_scan: bool = False) -> dict:
    """A bag as the live graph would record it, from the real world: odom/scan per step, then
    the command (``cmd_before_scan``: odom, command, scan); candidate goals (latched) and the
    true goal."""
    from rosbags.typesys.stores.ros2_jazzy import (builtin_interfaces__msg__Time as Time,
                                                   geometry_msgs__msg__Point as Point,
                                                   geometry_msgs__msg__Pose as Pose,
                                                   geometry_msgs__msg__PoseArray as PoseArray,
                                                   geometry_msgs__msg__PoseStamped as PoseStamped,
                                                   geometry_msgs__msg__Quaternion as Quat,
                                                   std_msgs__msg__Header as Header)

    from sim_bridge.world import World
    from sim_bridge.world_config import load_world

    cfg = load_world("test_map")
    world = World(cfg, seed=0)
    world.reset(seed=0)
    goals = np.array([[g.x, g.y] for g in cfg.goals])

    def pa(g):
        return bag_io.serialize(PoseArray(Header(Time(0, 0), "odom"), [
            Pose(Point(float(x), float(y), 0.0), Quat(0.0, 0.0, 0.0, 1.0)) for x, y in g]),
            "geometry_msgs/msg/PoseArray")

    rng = np.random.default_rng(5)
    t_ns = 1_000_000_000_000
    with bag_io.BagWriter(path) as w:
        w.add_topic("/odom", "nav_msgs/msg/Odometry", [bag_io.make_qos()])
        w.add_topic("/scan", "sensor_msgs/msg/LaserScan", [bag_io.make_qos("best_effort")])
        w.add_topic("/cmd_vel", "geometry_msgs/msg/Twist", [bag_io.make_qos()])
        w.add_topic("/candidate_goals", "geometry_msgs/msg/PoseArray", [bag_io.make_qos(durability="transient_local")])
        w.add_topic("/true_goal", "geometry_msgs/msg/PoseStamped", [bag_io.make_qos(durability="transient_local")])
        w.write("/candidate_goals", t_ns, pa(goals))
        w.write("/true_goal", t_ns + 1, bag_io.serialize(PoseStamped(Header(Time(0, 0), "odom"), Pose(
            Point(float(goals[2, 0]), float(goals[2, 1]), 0.0), Quat(0.0, 0.0, 0.0, 1.0))),
            "geometry_msgs/msg/PoseStamped"))
        sim_t = 0.0
        for i in range(steps):
            if loop and i == steps // 2 + 10:  # the simulator restarted: time jumps back
                world.reset(seed=1)
                sim_t = 0.0
            x, y, yaw = world.pose
            t_ns += 100_000_000
            w.write("/odom", t_ns, _odom(sim_t, x, y, yaw))
            w.write("/scan", t_ns + (6_000_000 if cmd_before_scan else 1000), _scan(sim_t, world.scan()))
            v, om = float(rng.uniform(0, 0.5)), float(rng.uniform(-1, 1))
            w.write("/cmd_vel", t_ns + 5_000_000, _twist(v, om))
            if goal_switch and i == steps // 2:
                w.write("/candidate_goals", t_ns + 6_000_000, pa(goals[:3]))
            world.step(v, om)
            sim_t += 0.1
    return {"goals": goals}


@pytest.mark.parametrize("loop,settings", [
    (True, dict(measure="advantage", temperature=0.5, score_floor=1.0)),
    (False, dict(measure="advantage", temperature=0.5, score_floor=1.0)),
    # every setting of the action model reaches the offline path, not only the defaults
    (False, dict(measure="boltzmann", temperature=2.0, beta=3.0, action_grid=5)),
], ids=["time-jumps-back", "in-order", "in-order-boltzmann-beta3-grid5"])
def test_offline_equals_online_recognizer(tmp_path, small_model, loop, settings):
    """The batched offline path gives what the online Recognizer gives message by message
    under the node's rules: a new goal set and a jump back in time restart it (scores and
    prev_cmd); the observation time is the odometry stamp."""
    from gr_drl_ros.core.recognizer import Observation, Recognizer, RecognizerConfig
    from gr_drl_ros.core.td3 import load_policy
    from sim_bridge.world_config import load_world

    info = _drive_bag(tmp_path / "b", goal_switch=True, loop=loop)
    policy = load_policy(small_model)
    cfg = RecognizerConfig(**settings)
    data = bag_eval.read_bag_data(tmp_path / "b")
    assert len(data.cmds) == 80 and len(data.odom_ns) == 80 and len(data.scan_ns) == 80
    w = load_world("test_map")
    ev = bag_eval.evaluate_data(data, policy, cfg, world_goals=info["goals"], world_ids=[g.name for g in w.goals])
    assert len(ev.t) == 80 and ev.delivered.all()
    rec = Recognizer(policy, info["goals"], cfg, [g.name for g in w.goals])
    prev = (0.0, 0.0)
    for k in range(80):  # the bag is written in step order: odometry k, scan k, command k
        if k == 41:  # the 3-goal set arrived after the 41st command: restart
            assert rec.set_goals(info["goals"][:3], ["G1", "G2", "G3"])
            prev = (0.0, 0.0)
        if loop and k == 50:  # time went back (the simulator restarted): restart
            rec.reset()
            prev = (0.0, 0.0)
        t = float(data.odom_ns[k]) / 1e9
        assert ev.stamps[k] == data.odom_ns[k] == data.scan_ns[k]
        p = rec.update(Observation(t, tuple(data.odom_poses[k]), data.scans[k], prev, tuple(data.cmds[k])))
        prev = tuple(data.cmds[k])
        # float32 networks: a 4096-row pass and a 3-row pass may round differently (~1e-8)
        np.testing.assert_allclose(ev.posteriors[k], p, rtol=0, atol=1e-6)
        assert ev.goal_ids[k] == rec.goal_ids
    assert ev.t[0] == 0.0 and ev.t[49] == pytest.approx(4.9) and ev.t[50] == (0.0 if loop else pytest.approx(5.0))
    assert ev.true_goal_id == "G3"
    assert ev.segment.tolist() == ([0] * 41 + [1] * 9 + [2] * 30 if loop else [0] * 41 + [1] * 39)


def test_commands_racing_their_scans_pair_as_in_step_order(tmp_path, small_model):
    """A bag whose commands arrive before the scans of their steps (a zero-latency controller)
    gives the same observations as the bag in step order: pairing is by stamp, not by the
    recorder's receive order."""
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.core.td3 import load_policy

    _drive_bag(tmp_path / "ordered", steps=40)
    _drive_bag(tmp_path / "racing", steps=40, cmd_before_scan=True)
    policy = load_policy(small_model)
    cfg = RecognizerConfig(measure="likelihood")
    ev = [bag_eval.evaluate_data(bag_eval.read_bag_data(tmp_path / n), policy, cfg) for n in ("ordered", "racing")]
    racing = bag_eval.read_bag_data(tmp_path / "racing")
    k = racing.kinds[racing.kinds != bag_eval.KIND_GOALS]
    assert k[:3].tolist() == [bag_eval.KIND_ODOM, bag_eval.KIND_CMD, bag_eval.KIND_SCAN]  # the race is in the bag
    assert ev[0].stamps.tolist() == ev[1].stamps.tolist() and len(ev[0].t) == 40
    for a, b in zip(ev[0].posteriors, ev[1].posteriors):
        np.testing.assert_array_equal(a, b)


def test_non_finite_message_fields_are_skipped_before_conversion(tmp_path, small_model):
    """An odometry whose quaternion has an infinite component (it converts to a finite yaw) and a
    scan whose range_max is NaN are skipped as messages, as recognizer_node skips them."""
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.core.td3 import load_policy

    with bag_io.BagWriter(tmp_path / "b") as w:
        for name, typ in (("/odom", "nav_msgs/msg/Odometry"), ("/scan", "sensor_msgs/msg/LaserScan"),
                          ("/cmd_vel", "geometry_msgs/msg/Twist")):
            w.add_topic(name, typ)
        for k in range(6):
            t, ns = 0.1 * k, 10**9 + k * 10**8
            odom = _odom(t, -4.0 + 0.1 * k, 0.0, 0.0)
            if k == 2:
                from nav_msgs.msg import Odometry
                from rclpy.serialization import deserialize_message, serialize_message

                m = deserialize_message(odom, Odometry)
                m.pose.pose.orientation.z = math.inf
                odom = serialize_message(m)
            w.write("/odom", ns, odom)
            w.write("/scan", ns + 1, _scan(t, [3.0] * 180, rmax=math.nan if k == 4 else 7.0))
            w.write("/cmd_vel", ns + 2, _twist(0.2, 0.0))
    data = bag_eval.read_bag_data(tmp_path / "b")
    assert data.odom_ok.tolist() == [True, True, False, True, True, True]
    assert data.scan_ok.tolist() == [True, True, True, True, False, True]
    goals, ids = bag_eval.node_goals(None, data)
    ev = bag_eval.evaluate_data(data, load_policy(small_model), RecognizerConfig(), world_goals=goals, world_ids=ids)
    # step 2's command answers step 1's odometry (a second observation for its stamp: skipped);
    # step 4's command gets step 3's scan, as for a lost scan
    assert ev.stamps.tolist() == [10**8 * k for k in (0, 1, 3, 4, 5)]
    assert any("2 messages with a non-finite field skipped" in p for p in ev.problems), ev.problems


def test_cli_writes_csv_and_plot(tmp_path, small_model):
    _drive_bag(tmp_path / "b", steps=30)
    out = subprocess.run([sys.executable, "-m", "gr_drl_ros.evaluation.bag", str(tmp_path / "b"), "--model",
                          str(small_model), "--out", str(tmp_path / "ev"), "--plot", "--observability", "0.5"],
                         capture_output=True, text=True, cwd=REPO, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "final answer:" in out.stdout and "true goal: G3" in out.stdout
    lines = (tmp_path / "ev" / "posteriors.csv").read_text().splitlines()
    assert lines[0] == "t,segment,delivered,best,p_G1,p_G2,p_G3,p_G4,p_G5" and len(lines) == 31
    delivered = [int(r.split(",")[2]) for r in lines[1:]]
    assert 13 <= sum(delivered) <= 17  # observability 0.5
    assert (tmp_path / "ev" / "posteriors.png").stat().st_size > 5000


def test_cli_bad_bags_clear_errors(tmp_path, small_model, capsys):
    def run(path, *extra):
        rc = bag_eval.main([str(path), "--model", str(small_model), *extra])
        out = capsys.readouterr()
        return rc, out.out, out.err

    rc, _, err = run(tmp_path / "nope")
    assert rc == 2 and "does not exist" in err
    # missing required topics: named, with what the bag does have
    with bag_io.BagWriter(tmp_path / "odom_only") as w:
        w.add_topic("/odom", "nav_msgs/msg/Odometry")
        w.write("/odom", 1, _odom(0.0, 0.0, 0.0, 0.0))
    rc, _, err = run(tmp_path / "odom_only")
    assert rc == 2 and "/scan, /cmd_vel" in err and "/odom (1)" in err
    # corrupt
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(b"not an mcap file at all" * 10)
    rc, _, err = run(tmp_path / "junk")
    assert rc == 2 and "not an MCAP file" in err
    # empty
    with bag_io.BagWriter(tmp_path / "empty") as w:
        w.add_topic("/odom", "nav_msgs/msg/Odometry")
    rc, _, err = run(tmp_path / "empty")
    assert rc == 2 and "holds no messages" in err
    # truncated inside its only chunk (no metadata either): a warning naming the cut, and the
    # complete messages before it are still evaluated
    _drive_bag(tmp_path / "full", steps=40)
    data = (tmp_path / "full" / "full_0.mcap").read_bytes()
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / "cut_0.mcap").write_bytes(data[: len(data) * 2 // 3])
    rc, out, err = run(tmp_path / "cut")
    assert rc == 0, err
    assert "truncated at byte" in err and "final answer:" in out
    n = int(out.split(":")[1].split()[0])
    assert 20 <= n < 40  # about two thirds of the 40 observations
    # no goal set in the bag: the node's default (the test map's goals), or another world's
    with bag_io.BagWriter(tmp_path / "nogoals") as w:
        for name, t in (("/odom", "nav_msgs/msg/Odometry"), ("/scan", "sensor_msgs/msg/LaserScan"),
                        ("/cmd_vel", "geometry_msgs/msg/Twist")):
            w.add_topic(name, t)
        w.write("/odom", 1, _odom(0.0, -4.0, 0.0, 0.0))
        w.write("/scan", 2, _scan(0.0, [3.0] * 180))
        w.write("/cmd_vel", 3, _twist(0.2, 0.0))
    rc, out, err = run(tmp_path / "nogoals")
    assert rc == 0, err
    assert "1 observations" in out and "G5=" in out
    rc, _, err = run(tmp_path / "nogoals", "--world", "no_such_world")
    assert rc == 2 and "no_such_world" in err


def test_core_imports_without_rclpy(tmp_path, small_model):
    _drive_bag(tmp_path / "b", steps=10)
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "for m in ('geometry_msgs', 'nav_msgs', 'sensor_msgs', 'std_msgs'): sys.modules[m] = None\n"
            "from gr_drl_ros.evaluation import bag as bag_eval\n"
            f"sys.exit(bag_eval.main([{str(tmp_path / 'b')!r}, '--model', {str(small_model)!r}]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "final answer:" in out.stdout


SHIPPED_BAGS = {"static_G3": "G3", "static_G1": "G1", "dynamic_G5": "G5", "dynamic_G2": "G2"}
#: the recogniser settings the live node ran with when the shipped bags were recorded
#: (bags/README.md); the recorded goal_estimate holds the posteriors of these settings
RECORDED_WITH = dict(measure="maxutil", critic_head="q1", temperature=1.0, sigma=0.3, forgetting=0.0,
                     reorder_tolerance_s=0.5, hold_below=0.0, own_actor_prior=0.0, distance_weight=0.0,
                     advantage_weight=0.0)
#: the model they were recorded with: the shipped policy before its critic refit (same actor)
RECORDED_MODEL = REPO / "models" / "legacy" / "gr_drl_td3_preprotocol.pt"


@pytest.mark.parametrize("name", sorted(SHIPPED_BAGS))
def test_shipped_bag_reproduces_the_live_posteriors(name):
    """Offline recognition of a bag recorded from the live demo gives the posteriors the live
    recognizer_node published in it (its goal_estimate), and ends on the bag's true goal."""
    from gr_drl_ros.core.recognizer import RecognizerConfig
    from gr_drl_ros.core.td3 import load_policy

    path = REPO / "bags" / name
    data = bag_eval.read_bag_data(path)
    assert data.true_goal_name == SHIPPED_BAGS[name] and data.true_goal is not None
    assert len(data.estimates) >= 100
    goals, ids = bag_eval.node_goals(None, data)
    ev = bag_eval.evaluate_data(data, load_policy(RECORDED_MODEL), RecognizerConfig(**RECORDED_WITH),
                                world_goals=goals, world_ids=ids)
    assert ev.n_matched == len(data.estimates)  # every recorded estimate has its offline twin
    assert ev.recorded_max_abs_diff < 1e-3
    assert ev.true_goal_id == SHIPPED_BAGS[name] and ev.final_id == SHIPPED_BAGS[name]
