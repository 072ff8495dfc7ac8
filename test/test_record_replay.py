"""record_bag and replay_bag as real processes over DDS (loopback, own domain id)."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml

from gr_drl_ros.bags import io as bag_io
from ros_helpers import spin_until


def _metadata_count(bag: Path) -> int:
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return int(info["message_count"])
    except Exception:
        return -1


def _executor(ros, *nodes):
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros.context)
    for n in nodes:
        ex.add_node(n)
    return ex


def _wait_matched(ex, pubs, timeout=30.0) -> bool:
    return spin_until(None, lambda: all(p.get_subscription_count() > 0 for p in pubs), timeout, executor=ex)


def test_record_sigint_keeps_every_message(ros):
    """Known counts on reliable, sensor-data and latched topics, one appearing late, in a
    namespace: all of them in the bag, read by rosbags, mcap + mcap-ros2 and rclpy."""
    import rclpy
    from geometry_msgs.msg import Pose, PoseArray, Twist
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import LaserScan

    from gr_drl_ros.nodes import qos

    node = rclpy.create_node("src", namespace="/robot1", context=ros.context)
    goals = node.create_publisher(PoseArray, qos.CANDIDATE_GOALS, qos.LATCHED_QOS)
    ga = PoseArray()
    ga.header.frame_id = "map"
    ga.poses = [Pose() for _ in range(5)]
    for k, p in enumerate(ga.poses):
        p.position.x = float(k)
    ex = _executor(ros, node)
    goals.publish(ga)  # before the recorder exists: transient-local must still deliver it
    odom_pub = node.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
    scan_pub = node.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
    out = ros.tmp / "rec"
    rec = ros.start("record_bag", "-o", str(out), "odom", "scan", "cmd_vel", "candidate_goals",
                    "--ros-args", "-r", "__ns:=/robot1")
    assert _wait_matched(ex, [odom_pub, scan_pub, goals]), rec.output()
    n = 150
    for i in range(n):
        o = Odometry()
        o.header.stamp.sec = i
        o.pose.pose.position.x = 0.01 * i
        odom_pub.publish(o)
        s = LaserScan()
        s.header.stamp.sec = i
        s.ranges = [float(i)] * 180
        scan_pub.publish(s)
        time.sleep(0.01)
    # cmd_vel appears only now: the recorder must discover it
    cmd_pub = node.create_publisher(Twist, qos.CMD_VEL, qos.RELIABLE_QOS)
    assert _wait_matched(ex, [cmd_pub]), rec.output()
    for i in range(40):
        t = Twist()
        t.linear.x = 0.001 * i
        cmd_pub.publish(t)
        time.sleep(0.01)
    total = 1 + 2 * n + 40
    # the recorder rewrites metadata.yaml every second: wait until it holds everything
    deadline = time.time() + 30
    while time.time() < deadline and _metadata_count(out) < total:
        time.sleep(0.2)
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    node.destroy_node()

    bag = bag_io.open_bag(out)
    assert bag.problems == [] and not bag.truncated
    counts = {k: v.count for k, v in bag.topics.items()}
    assert counts == {"/robot1/odom": n, "/robot1/scan": n, "/robot1/cmd_vel": 40, "/robot1/candidate_goals": 1}
    # rosbags
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as r:
        assert {c.topic: c.msgcount for c in r.connections} == counts
        stamps = [r.deserialize(raw, c.msgtype).header.stamp.sec for c, _, raw in r.messages()
                  if c.topic == "/robot1/odom"]
        qos_rec = {c.topic: c.ext.offered_qos_profiles[0] for c in r.connections}
    assert stamps == list(range(n))
    assert qos_rec["/robot1/scan"].reliability == bag_io.QosReliability.BEST_EFFORT
    assert qos_rec["/robot1/candidate_goals"].durability == bag_io.QosDurability.TRANSIENT_LOCAL
    # mcap + mcap-ros2-support
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    by_topic: dict = {}
    with open(bag.files[0], "rb") as f:
        for _, ch, _, dm in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(ch.topic, []).append(dm)
    assert {k: len(v) for k, v in by_topic.items()} == counts
    assert [s.ranges[0] for s in by_topic["/robot1/scan"]] == [float(i) for i in range(n)]
    assert [p.position.x for p in by_topic["/robot1/candidate_goals"][0].poses] == [0.0, 1.0, 2.0, 3.0, 4.0]
    # rclpy
    cmds = [deserialize_message(m.data, Twist).linear.x for m in bag.messages(["/robot1/cmd_vel"])]
    assert cmds == pytest.approx([0.001 * i for i in range(40)])


def test_record_sigkill_keeps_everything_flushed(ros):
    import rclpy
    from std_msgs.msg import Int64

    from gr_drl_ros.nodes import qos

    node = rclpy.create_node("src", context=ros.context)
    pub = node.create_publisher(Int64, qos.COLLISION + "_count", qos.RELIABLE_QOS)
    ex = _executor(ros, node)
    out = ros.tmp / "killed"
    rec = ros.start("record_bag", "-o", str(out), qos.COLLISION + "_count", "--flush-interval", "0.5")
    assert _wait_matched(ex, [pub]), rec.output()
    i, seen_flushed = 0, -1
    deadline = time.time() + 60
    while time.time() < deadline:
        pub.publish(Int64(data=i))
        i += 1
        time.sleep(0.01)
        if i % 20 == 0:
            seen_flushed = _metadata_count(out)
            if seen_flushed >= 150:
                break
    for _ in range(30):  # more after the last flush we looked at: some of it may be lost
        pub.publish(Int64(data=i))
        i += 1
        time.sleep(0.01)
    rec.stop(signal.SIGKILL)
    node.destroy_node()
    assert seen_flushed >= 150, rec.output()
    bag = bag_io.open_bag(out)
    assert bag.truncated and any("truncated" in p for p in bag.problems)
    vals = [bag_io.deserialize(m.data, m.msgtype).data for m in bag.messages()]
    assert len(vals) >= seen_flushed  # everything flushed before the kill is there
    assert vals == list(range(len(vals)))  # a gap-free prefix of what was published
    rec_path = ros.tmp / "recovered"
    bag_io.recover_bag(out, rec_path)
    from rosbags.highlevel import AnyReader

    with AnyReader([rec_path]) as r:
        assert sum(c.msgcount for c in r.connections) == len(vals)


def test_record_splits_by_duration_with_params(ros):
    """Splitting by duration, set as a ROS parameter (as a launch/params file does): every
    message in one of the .mcap files, all listed in metadata.yaml, rosbags reads them all."""
    import rclpy
    from rosbags.highlevel import AnyReader
    from std_msgs.msg import Int64

    from gr_drl_ros.nodes import qos

    node = rclpy.create_node("src", context=ros.context)
    pub = node.create_publisher(Int64, "ticks", qos.RELIABLE_QOS)
    ex = _executor(ros, node)
    out = ros.tmp / "split"
    rec = ros.start("record_bag", "--ros-args", "-p", f"output:={out}", "-p", "topics:=[ticks]",
                    "-p", "max_bag_duration:=1.0")
    assert _wait_matched(ex, [pub]), rec.output()
    n = 70
    for i in range(n):  # about 3.5 s
        pub.publish(Int64(data=i))
        time.sleep(0.05)
    deadline = time.time() + 30
    while time.time() < deadline and _metadata_count(out) < n:
        time.sleep(0.2)
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    node.destroy_node()
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    files = info["relative_file_paths"]
    assert len(files) >= 3 and files[0] == "split_0.mcap" and all((out / f).is_file() for f in files)
    assert sum(f["message_count"] for f in info["files"]) == n
    with AnyReader([out]) as r:
        vals = [r.deserialize(raw, c.msgtype).data for c, _, raw in r.messages()]
    assert vals == list(range(n))


def test_record_refuses_existing_output(ros):
    out = ros.tmp / "exists"
    out.mkdir()
    p = ros.start("record_bag", "-o", str(out))
    assert p.proc.wait(30) == 2
    assert "exists already" in p.output()


def test_replay_timing_topics_remap_qos_and_clock(ros):
    """A bag written here replays: selection, remap, recorded QoS (latched goals reach a late
    subscriber), rate, and /clock generated from the bag that drives a sim-time node."""
    import rclpy
    from geometry_msgs.msg import PoseArray
    from rclpy.parameter import Parameter
    from std_msgs.msg import Int64

    from gr_drl_ros.nodes import qos

    from rosbags.typesys.stores.ros2_jazzy import (builtin_interfaces__msg__Time as Time,
                                                   geometry_msgs__msg__PoseArray as RPoseArray,
                                                   std_msgs__msg__Header as Header,
                                                   std_msgs__msg__Int64 as RInt64)

    bag_path = ros.tmp / "src"
    t0 = 1_700_000_000_000_000_000
    with bag_io.BagWriter(bag_path) as w:
        w.add_topic("/count", "std_msgs/msg/Int64", [bag_io.make_qos()])
        w.add_topic("/other", "std_msgs/msg/Int64", [bag_io.make_qos()])
        w.add_topic("/candidate_goals", "geometry_msgs/msg/PoseArray",
                    [bag_io.make_qos(durability="transient_local", depth=1)])
        w.write("/candidate_goals", t0, bag_io.serialize(
            RPoseArray(Header(Time(0, 0), "map"), []), "geometry_msgs/msg/PoseArray"))
        for i in range(40):  # 4 s of bag time at 10 Hz
            ts = t0 + i * 100_000_000
            w.write("/count", ts, bag_io.serialize(RInt64(i), "std_msgs/msg/Int64"))
            w.write("/other", ts, bag_io.serialize(RInt64(-i), "std_msgs/msg/Int64"))

    node = rclpy.create_node("sink", context=ros.context,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    got, other, clock_seen = [], [], []
    node.create_subscription(Int64, "renamed", lambda m: got.append(m.data), qos.RELIABLE_QOS)
    node.create_subscription(Int64, "other", lambda m: other.append(m.data), qos.RELIABLE_QOS)
    node.create_subscription(
        __import__("rosgraph_msgs.msg", fromlist=["Clock"]).Clock, qos.CLOCK,
        lambda m: clock_seen.append(m.clock.sec + m.clock.nanosec * 1e-9), qos.CLOCK_QOS)
    ex = _executor(ros, node)
    play = ros.start("replay_bag", str(bag_path), "--rate", "2", "--clock", "--topics", "count",
                     "candidate_goals", "--remap", "count:=renamed", "--wait-for-subscriber", "renamed")
    assert spin_until(None, lambda: len(got) == 40 or not play.alive(), 60, executor=ex), play.output()
    spin_until(None, lambda: not play.alive(), 30, executor=ex)
    assert got == list(range(40)), play.output()
    assert other == []  # not selected
    # generated /clock runs through the bag's time and drives the sim-time node
    assert clock_seen and abs(clock_seen[0] - t0 / 1e9) < 1.0
    assert abs(max(clock_seen) - (t0 / 1e9 + 3.9)) < 0.5
    assert abs(node.get_clock().now().nanoseconds / 1e9 - max(clock_seen)) < 0.5
    node.destroy_node()

    # latched topic as recorded: a subscriber that joins after the message went out still gets it
    play = ros.start("replay_bag", str(bag_path), "--topics", "candidate_goals", "count")
    assert play.wait_for_output("playing", 30), play.output()
    late = rclpy.create_node("late", context=ros.context)
    goals = []
    late.create_subscription(PoseArray, "candidate_goals", lambda m: goals.append(m.header.frame_id),
                             qos.LATCHED_QOS)
    ex = _executor(ros, late)
    assert spin_until(None, lambda: goals == ["map"] or not play.alive(), 30, executor=ex), play.output()
    late.destroy_node()


def test_replay_bad_bag_clear_error(ros):
    p = ros.start("replay_bag", str(ros.tmp / "no_such_bag"))
    assert p.proc.wait(30) == 2
    assert "does not exist" in p.output()


REPO = Path(__file__).resolve().parents[1]


def test_replay_shipped_bag_into_recognizer_node(ros):
    """A shipped bag replayed with its /clock into recognizer_node over DDS: the node ends on
    the bag's true goal, and the bag's /clock is what sim-time nodes see."""
    import rclpy
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from gr_drl_ros.nodes import qos

    bag_path = REPO / "bags" / "static_G3"
    bag = bag_io.open_bag(bag_path)
    true_name = bag_io.deserialize(next(bag.messages(["/true_goal/name"])).data, "std_msgs/msg/String").data
    clocks = [bag_io.deserialize(m.data, m.msgtype).clock for m in bag.messages(["/clock"])]
    last_clock = clocks[-1].sec + clocks[-1].nanosec * 1e-9
    rec = ros.start("recognizer_node", "--ros-args", "-p", "use_sim_time:=true")
    node = rclpy.create_node("watch", context=ros.context,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex = _executor(ros, node)
    est, clock_seen = [], []
    node.create_subscription(JointState, qos.GOAL_ESTIMATE, est.append, qos.RELIABLE_QOS)
    node.create_subscription(Clock, qos.CLOCK, lambda m: clock_seen.append(m.clock.sec + m.clock.nanosec * 1e-9),
                             qos.CLOCK_QOS)
    assert spin_until(None, lambda: node.count_publishers(qos.GOAL_ESTIMATE) > 0, 120, executor=ex), rec.output()
    play = ros.start("replay_bag", str(bag_path), "--clock", "--rate", "2",
                     "--topics", "odom", "scan", "cmd_vel", "--wait-for-subscriber", "odom", "scan", "cmd_vel")
    assert spin_until(None, lambda: not play.alive(), 120, executor=ex), play.output()
    spin_until(None, lambda: False, 1.0, executor=ex)  # the last estimates in flight
    assert play.proc.returncode == 0, play.output()
    assert len(est) >= 150, rec.output()
    final = est[-1]
    assert list(final.name)[int(max(range(len(final.position)), key=lambda i: final.position[i]))] == true_name
    # the bag's /clock drove sim time: the watcher's clock ends at the bag's last /clock
    assert clock_seen and max(clock_seen) == pytest.approx(last_clock, abs=1e-6)
    assert node.get_clock().now().nanoseconds / 1e9 == pytest.approx(last_clock, abs=1e-6)
    # the estimates carry the bag's odometry stamps (sim time), in order
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in est]
    assert stamps == sorted(stamps) and stamps[-1] <= last_clock + 1e-6
    node.destroy_node()


def _live_graph(ros, rates_hz: dict[str, float]):
    """Publishers of Int64 counters at the given rates and a separate counting subscriber,
    spun in a background thread. Returns (pub node, publishers, received per topic, stop)."""
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Int64

    # deep publisher history: a slow reader must not lose samples to the writer's own queue
    pub_qos = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
    src = rclpy.create_node("live_src", context=ros.context)
    counter = rclpy.create_node("live_counter", context=ros.context)
    received: dict[str, list[int]] = {t: [] for t in rates_hz}
    lock = threading.Lock()
    pubs = {}
    for topic, hz in rates_hz.items():
        pub = src.create_publisher(Int64, topic, pub_qos)
        seq = iter(range(10**9))
        src.create_timer(1.0 / hz, lambda p=pub, s=seq: p.publish(Int64(data=next(s))))
        pubs[topic] = pub

        def on_msg(m, t=topic):
            with lock:
                received[t].append(m.data)
        counter.create_subscription(Int64, topic, on_msg, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(src)
    ex.add_node(counter)
    done = threading.Event()

    def spin():
        while not done.is_set():
            ex.spin_once(timeout_sec=0.01)

    th = threading.Thread(target=spin, daemon=True)
    th.start()

    def snapshot():
        with lock:
            return {t: list(v) for t, v in received.items()}

    def stop():
        done.set()
        th.join(5)
        ex.shutdown(timeout_sec=1.0)
        src.destroy_node()
        counter.destroy_node()

    return pubs, snapshot, stop


@pytest.mark.parametrize("sig,to_group", [(signal.SIGINT, True), (signal.SIGINT, False), (signal.SIGTERM, False)],
                         ids=["sigint-group", "sigint", "sigterm"])
def test_record_stops_within_a_second_while_topics_are_live(ros, sig, to_group):
    """Live publishers at 10 Hz and 200 Hz never leave the recorder a quiet gap: a stop request
    must still close the bag within 1 s, exit 0 without a traceback, and keep every message that
    a separate counting subscriber had received before the signal."""
    import os

    rates = {"slow_ticks": 10.0, "fast_ticks": 200.0}
    pubs, snapshot, stop_graph = _live_graph(ros, rates)
    out = ros.tmp / "live"
    rec = ros.start("record_bag", "-o", str(out), *rates, "--flush-interval", "0.5")
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not all(p.get_subscription_count() >= 2 for p in pubs.values()):
            time.sleep(0.05)
        assert all(p.get_subscription_count() >= 2 for p in pubs.values()), rec.output()
        matched = snapshot()  # what went out before the recorder's reader matched is not its to keep
        deadline = time.time() + 30  # record 1.5 s of the slow topic and until a flush shows data
        while time.time() < deadline and (_metadata_count(out) < 150 or
                                          len(snapshot()["slow_ticks"]) < len(matched["slow_ticks"]) + 15):
            time.sleep(0.1)
        assert _metadata_count(out) >= 150, rec.output()
        seen = snapshot()
        t_sig = time.monotonic()
        (os.killpg if to_group else os.kill)(rec.proc.pid, sig)
        closed_after = None
        while time.monotonic() - t_sig < 10 and closed_after is None:
            try:
                if not bag_io.open_bag(out).truncated:  # footer written: the bag is closed
                    closed_after = time.monotonic() - t_sig
            except bag_io.BagError:
                pass
            if closed_after is None:
                time.sleep(0.02)
        try:
            code = rec.proc.wait(10)
        except Exception:
            code = None
        exit_after = time.monotonic() - t_sig
    finally:
        stop_graph()
    print(f"record_bag {signal.Signals(sig).name}{' (group)' if to_group else ''}: bag closed "
          f"{closed_after:.3f} s, process gone {exit_after:.3f} s after the signal")  # shown with -s
    assert closed_after is not None and closed_after < 1.0, (closed_after, rec.output()[-2000:])
    assert code == 0 and exit_after < 5.0, (code, exit_after, rec.output()[-2000:])
    assert "Traceback" not in rec.output()
    bag = bag_io.open_bag(out)
    assert bag.problems == [] and not bag.truncated
    for topic in rates:
        got = {bag_io.deserialize(m.data, m.msgtype).data for m in bag.messages([topic])}
        wanted = set(seen[topic]) - set(matched[topic])
        missing = sorted(wanted - got)
        assert len(wanted) > 10 and not missing, (topic, len(wanted), missing[:10])


def test_killed_bag_is_read_by_evaluate_replay_and_recover(ros):
    """A bag of a live drive (the shipped static_G3 replayed) whose recorder was SIGKILLed:
    evaluate bag, replay_bag and the recovery command all read it."""
    import subprocess
    import sys

    src_bag = REPO / "bags" / "static_G3"
    out = ros.tmp / "killed_drive"
    rec = ros.start("record_bag", "-o", str(out), "odom", "scan", "cmd_vel", "candidate_goals",
                    "--flush-interval", "0.3")
    assert rec.wait_for_output("recording", 60), rec.output()
    play = ros.start("replay_bag", str(src_bag), "--rate", "4", "--topics", "odom", "scan", "cmd_vel",
                     "candidate_goals", "--wait-for-subscriber", "odom", "scan", "cmd_vel")
    deadline = time.time() + 90
    while time.time() < deadline and _metadata_count(out) < 200 and play.alive():
        time.sleep(0.1)
    flushed = _metadata_count(out)
    rec.stop(signal.SIGKILL)
    play.stop()
    assert flushed >= 200, (flushed, rec.output()[-1500:], play.output()[-1500:])
    bag = bag_io.open_bag(out)
    assert bag.truncated and bag.message_count >= flushed
    bin_dir = Path(sys.executable).parent

    def run(*argv, timeout=300):
        return subprocess.run([str(a) for a in argv], capture_output=True, text=True, timeout=timeout,
                              env=ros.env, cwd=str(REPO))

    ev = run(bin_dir / "evaluate", "bag", out, "--json")
    assert ev.returncode == 0 and "Traceback" not in ev.stderr, ev.stderr[-2000:]
    assert '"observations"' in ev.stdout
    pl = run(bin_dir / "replay_bag", out, "--rate", "20")
    assert pl.returncode == 0 and "Traceback" not in pl.stderr + pl.stdout, (pl.stdout + pl.stderr)[-2000:]
    assert f"published {bag.message_count} messages" in pl.stdout + pl.stderr
    fixed = ros.tmp / "fixed_drive"
    rc = run(sys.executable, "-m", "gr_drl_ros.bags.io", "recover", out, fixed)
    assert rc.returncode == 0, rc.stderr
    info = run(sys.executable, "-m", "gr_drl_ros.bags.io", "info", fixed)
    assert info.returncode == 0 and "problem" not in info.stdout, info.stdout
    assert bag_io.open_bag(fixed).message_count == bag.message_count


@pytest.mark.parametrize("args,named", [
    (["--ros-args", "-p", "max_bag_size:=abc"], "parameter max_bag_size: got 'abc'; allowed: an integer in [0, "),
    (["--ros-args", "-p", "flush_interval:=nan"], "parameter flush_interval: got nan"),
    (["--ros-args", "-p", "flush_interval:=1e9"], "parameter flush_interval: got 1000000000.0"),
    (["--ros-args", "-p", "topics:=[1, 2]"], "parameter topics: got [1, 2]; allowed: a list of strings"),
    (["--ros-args", "-p", "all_topics:=maybe"], "parameter all_topics: got 'maybe'; allowed: true or false"),
    (["--ros-args", "-p", "max_bag_duration:=-1.0"], "parameter max_bag_duration: got -1.0"),
    (["--ros-args", "-p", "output:=''"], "parameter output: got ''"),
    (["--max-bag-duration", "inf"], "--max-bag-duration: got inf; allowed: a finite number in [0, "),
    (["--flush-interval", "nan"], "--flush-interval: got nan"),
    (["--ros-args", "-p", "broken"], "bad --ros-args"),
])
def test_record_bad_parameters_one_line_exit_2(ros, args, named):
    p = ros.start("record_bag", "-o", str(ros.tmp / "never"), "ticks", *args)
    assert p.proc.wait(60) == 2, p.output()
    out = p.output()
    assert named in out and "Traceback" not in out, out
    assert not (ros.tmp / "never").exists()


def test_record_int_for_a_float_parameter_is_accepted(ros):
    p = ros.start("record_bag", "-o", str(ros.tmp / "ok"), "ticks", "--ros-args", "-p", "flush_interval:=1")
    assert p.wait_for_output("recording", 60), p.output()
    assert p.stop(signal.SIGINT) == 0 and (ros.tmp / "ok" / "metadata.yaml").is_file()


@pytest.mark.parametrize("flags,named", [
    (["--rate", "nan"], "--rate: got nan; allowed: a finite number in [0.001, 10000]"),
    (["--rate", "0"], "--rate: got 0.0"),
    (["--rate", "1e400"], "--rate: got inf"),
    (["--start-offset", "inf"], "--start-offset: got inf"),
    (["--start-offset", "1e300"], "--start-offset: got 1e+300"),
    (["--start-offset", "500"], "--start-offset: got 500; allowed: at most the bag's length"),
    (["--clock-hz", "inf"], "--clock-hz: got inf"),
    (["--clock-hz", "-1"], "--clock-hz: got -1.0"),
    (["--delay", "nan"], "--delay: got nan"),
    (["--wait-timeout", "1e308"], "--wait-timeout: got 1e+308"),
])
def test_replay_bad_flags_one_line_exit_2(flags, named, capsys):
    """Checked before any DDS: no graph needed (main returns before rclpy.init)."""
    from gr_drl_ros.bags import replay

    assert replay.main([str(REPO / "bags" / "static_G3"), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"replay_bag: {err.split('replay_bag: ', 1)[1]}" and named in err and "\n" not in err, err


def test_replay_config_checks_its_numbers():
    from gr_drl_ros.bags.replay import ReplayConfig
    from gr_drl_ros.nodes.params import ParameterError

    assert ReplayConfig("b", rate=2).rate == 2.0
    with pytest.raises(ParameterError, match="--rate: got inf"):
        ReplayConfig("b", rate=float("inf"))


def test_message_class_imports_only_message_types():
    from gr_drl_ros.bags.record import message_class

    assert message_class("std_msgs/msg/Int64").__name__ == "Int64"
    for bad in ("os", "os/path/join", "no_such_pkg_xyz/msg/X", "std_msgs/srv/Int64", "std_msgs/msg/x;y", 5):
        with pytest.raises((ValueError, ImportError)):
            message_class(bad)
