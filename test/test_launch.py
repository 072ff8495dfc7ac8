"""``ros2 launch`` of the installed launch files, looked at with the real ROS 2 tools.

Uses the session's colcon build (``colcon_ws`` from ``test_colcon.py``) and the shipped model
(the nodes' default, ``paths.default_model()``, found in the colcon install's share dir).
``ros2 launch`` runs as its own process group and is stopped either as a terminal's Ctrl-C does
(SIGINT to the whole group: every node gets it from the "terminal" and again from launch) or
with SIGINT to the launch process only (it forwards SIGINT to its nodes); both must end with
exit code 0, nothing left running and no traceback. The group gets SIGINT, then SIGKILL, only
if that fails, and the test then fails too.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import time
from pathlib import Path
from gr_drl_ros.nodes.process import default_signal_handling

import pytest
import yaml

from ros_helpers import REPO, spin_until
from test_colcon import ROS2, colcon_ws, group_cmdlines, ros2  # noqa: F401 (colcon_ws: fixture)

TEST_MAP_GOALS = ["G1", "G2", "G3", "G4", "G5"]


class Launch:
    """``ros2 launch gr_drl_ros <file> <args>`` in its own process group, output to a log."""

    def __init__(self, env: dict, log_path: Path, launch_file: str, *args: str):
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen([ROS2, "launch", "gr_drl_ros", launch_file, *args], env=env,
                                     stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True,
                                     cwd=str(log_path.parent), preexec_fn=default_signal_handling)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 60.0, terminal: bool = False) -> tuple[int, list[str]]:
        """SIGINT to the launch process only, or with ``terminal`` to its whole process group (a
        Ctrl-C); returns (exit code, processes its group left behind). ``self.stop_s``: seconds
        from the SIGINT to the exit of ``ros2 launch``."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            if terminal:
                os.killpg(self.proc.pid, signal.SIGINT)
            else:
                self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        self.stop_s = time.monotonic() - t0
        # the `ros2` entry point can return a moment before the processes it started have
        # finished exiting: give the group a short deadline to empty
        deadline = time.time() + 30.0
        leftover = group_cmdlines(self.proc.pid)
        while leftover and self.proc.poll() is not None and time.time() < deadline:
            time.sleep(0.5)
            leftover = group_cmdlines(self.proc.pid)
        if self.proc.poll() is None or leftover:  # only when the clean stop failed
            for sig in (signal.SIGINT, signal.SIGKILL):
                try:
                    os.killpg(self.proc.pid, sig)
                except ProcessLookupError:
                    break
                time.sleep(3.0)
            self.proc.wait(10)
        self._log.close()
        return self.proc.returncode, leftover


@pytest.fixture
def launcher(ros, colcon_ws):  # noqa: F811 (the imported fixture)
    """Start launch files in the test's domain; whatever is still running is stopped at teardown."""
    started: list[Launch] = []

    def start(launch_file: str, *args: str) -> Launch:
        la = Launch(colcon_ws.env(ros.env), ros.tmp / f"launch-{len(started)}.log", launch_file, *args)
        started.append(la)
        return la

    yield start
    for la in started:
        if la.alive():
            la.stop()


def echo_once(env: dict, topic: str, msg_type: str, timeout: float, latched: bool = False,
              attempt_s: float = 30.0) -> dict:
    """The first message on ``topic`` as ``ros2 topic echo --once`` prints it (parsed YAML).

    ``latched``: ask for reliable transient-local explicitly. Without QoS flags, echo copies the
    QoS of the publishers it has discovered when it starts; under load, with no daemon, it may
    have discovered none yet and then subscribes volatile, which never gets a latched message
    published before it started (a CI run failed so). Each try lasts at most ``attempt_s``.
    """
    qos = ["--qos-reliability", "reliable", "--qos-durability", "transient_local"] if latched else []
    deadline = time.time() + timeout
    last = ""
    while time.time() < deadline:
        try:
            res = ros2(env, "topic", "echo", "--once", "--no-daemon", *qos, topic, msg_type,
                       timeout=max(5.0, min(attempt_s, deadline - time.time())))
        except subprocess.TimeoutExpired:
            last = f"(a try of {attempt_s:.0f} s timed out)"
            continue
        last = res.stdout + res.stderr
        if res.returncode == 0 and res.stdout.strip():
            return yaml.safe_load(_without_lost_notes(res.stdout).split("\n---")[0])
        time.sleep(1.0)
    raise AssertionError(f"no message on {topic} in {timeout:.0f} s: {last[-2000:]}")


def _without_lost_notes(text: str) -> str:
    """``ros2 topic echo``'s output without its notes of lost messages ("A message was lost!!!"
    and the tab-indented counts after it), which it prints among the messages when the machine
    is loaded (a CI run failed to parse one)."""
    return "\n".join(line for line in text.splitlines()
                     if not line.startswith("\t") and not line.startswith("A message was lost"))


def assert_posterior(est: dict, ids: list[str], frame_id: str) -> None:
    """A valid goal_estimate (sensor_msgs/JointState): ids, probabilities summing to 1, stamp."""
    assert est["name"] == ids, est
    post = [float(p) for p in est["position"]]
    assert len(post) == len(ids) and all(0.0 <= p <= 1.0 for p in post), post
    assert math.isclose(sum(post), 1.0, abs_tol=1e-6), post
    assert len(est["velocity"]) == len(ids), est  # running score per goal
    stamp = est["header"]["stamp"]
    assert stamp["sec"] + stamp["nanosec"] * 1e-9 > 0.0, stamp  # observation time: sim time
    assert est["header"]["frame_id"] == frame_id, est["header"]


def node_params(ros, node_name: str, names: list[str], timeout: float = 120.0) -> tuple[list[str], dict]:
    """(every parameter the node declares, the values of ``names``), over its parameter services.

    (Not ``ros2 param dump``: rclpy's get_parameters service answers nothing at all when one of
    the names is a declared but unset parameter, so the dump of such a node is ``{}``.)
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    node = rclpy.create_node("param_probe", context=ros.context)
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(node)
    try:
        client = AsyncParameterClient(node, node_name)
        assert client.wait_for_services(timeout_sec=timeout), f"no parameter services of {node_name}"
        declared = set(_call(ex, client.list_parameters(), timeout).result.names)
        missing = sorted(set(names) - declared)
        assert not missing, f"{missing} are not parameters of {node_name} (it has {sorted(declared)})"
        values = _call(ex, client.get_parameters(list(names)), timeout).values
        assert len(values) == len(names), (node_name, names, values)
        py = {n: parameter_value_to_python(v) for n, v in zip(names, values)}
        return sorted(declared), {n: list(v) if isinstance(v, (list, tuple)) or hasattr(v, "tolist") else v
                                  for n, v in py.items()}
    finally:
        ex.shutdown()
        node.destroy_node()


def _call(executor, future, timeout: float):
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    assert future.done() and future.result() is not None, f"parameter service call: {future.exception()}"
    return future.result()


def docs_parameter_rows() -> dict[str, set[str]]:
    """{node: parameter names} of the parameter tables in README.md (a ``### `node` `` heading, then
    rows that start with ``| `name` |``)."""
    rows: dict[str, set[str]] = {}
    node = None
    for line in (REPO / "README.md").read_text().splitlines():
        if line.startswith("#"):
            m = re.match(r"^###\s+`([\w/]+)`\s*$", line)
            node = m.group(1) if m else None
            if node:
                rows.setdefault(node, set())
        m = re.match(r"^\|\s*`([\w.]+)`\s*\|", line)
        if m and node:
            rows[node].add(m.group(1))
    return rows


def params_file(colcon_ws, name: str) -> dict:  # noqa: F811
    """The ``ros__parameters`` of an installed params file (the ``/**`` section)."""
    return yaml.safe_load((colcon_ws.share / "config" / name).read_text())["/**"]["ros__parameters"]


def test_demo_launch_estimate_params_and_bag(ros, colcon_ws, launcher):  # noqa: F811
    """The demo: a valid posterior on goal_estimate, params files in effect, live param change
    taken and a bad one refused with the node's reason, and the bag recorded on SIGINT."""
    env = colcon_ws.env(ros.env)
    bag = ros.tmp / "demo_bag"
    demo = launcher("demo.launch.py", "true_goal:=G2", "record:=true", f"bag:={bag}")

    est = echo_once(env, "/goal_estimate", "sensor_msgs/msg/JointState", timeout=180.0)
    assert_posterior(est, TEST_MAP_GOALS, "odom")

    # the installed params files were loaded (every key declared, its value in effect), the
    # launch arguments came on top of them (goal_name: G1 in the file, G2 from true_goal), and
    # the README has a row for every parameter each node declares
    docs = docs_parameter_rows()
    for node, fname, overridden, sim_time in (
            ("/sim_node", "sim_node.yaml", {}, False),  # the simulator owns the clock
            ("/recognizer_node", "recognizer.yaml", {}, True),
            ("/navigator_node", "navigator.yaml", {"goal_name": "G2"}, True),
            ("/record_bag", "record.yaml", {}, True)):
        in_file = params_file(colcon_ws, fname)
        declared, live = node_params(ros, node, [*in_file, "use_sim_time"])
        for key, value in in_file.items():
            want = overridden.get(key, value)
            same = live[key] == want or (isinstance(want, float) and math.isnan(want) and math.isnan(live[key]))
            assert same, f"{node} {key}: {live[key]!r}, {fname}: {value!r}"
        assert live["use_sim_time"] is sim_time, node
        undocumented = sorted(set(declared) - docs.get(node.strip("/"), set()))
        assert not undocumented, f"README.md has no row for {node} parameters {undocumented}"

    # a filter parameter changes live, and a bad value is refused with the node's reason
    ok = ros2(env, "param", "set", "--no-daemon", "--timeout", "30", "/recognizer_node", "observability", "0.5",
              timeout=90.0)
    assert "Set parameter successful" in ok.stdout, ok.stdout + ok.stderr
    got = ros2(env, "param", "get", "--no-daemon", "--timeout", "30", "/recognizer_node", "observability",
               timeout=90.0)
    assert "Double value is: 0.5" in got.stdout, got.stdout + got.stderr
    bad = ros2(env, "param", "set", "--no-daemon", "--timeout", "30", "/recognizer_node", "observability", "0.0",
               timeout=90.0)
    refused = bad.stdout + bad.stderr  # (ros2 param set prints the refusal on stderr)
    assert "Setting parameter failed: observability=0.0 must be in (0, 1]" in refused, refused  # the reason
    got = ros2(env, "param", "get", "--no-daemon", "--timeout", "30", "/recognizer_node", "observability",
               timeout=90.0)
    assert "Double value is: 0.5" in got.stdout, got.stdout + got.stderr
    assert demo.alive(), demo.output()[-4000:]  # (the robot may have reached G2 by now: no new estimates)
    # the README's second terminal, started late: the current estimate is latched, and
    # /diagnostics says how the recogniser is doing
    latest = echo_once(env, "/goal_estimate/latest", "sensor_msgs/msg/JointState", timeout=90.0,
                       latched=True)
    assert_posterior(latest, TEST_MAP_GOALS, "odom")
    diag = echo_once(env, "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", timeout=60.0)
    keys = {kv["key"] for kv in diag["status"][0]["values"]}
    assert {"updates_per_s", "latency_ms_p50", "goals", "scan_denoise_active"} <= keys, diag

    rc, leftover = demo.stop(terminal=True)  # Ctrl-C in the terminal
    out = demo.output()
    assert rc == 0 and not leftover, f"ros2 launch rc {rc}, left running: {leftover}\n{out[-4000:]}"
    assert "KeyboardInterrupt" not in out and "exit code -2" not in out, out[-6000:]
    print(f"demo.launch.py: ros2 launch exited {demo.stop_s:.1f} s after a group SIGINT")
    assert "parameters changed: observability" in out, out[-4000:]
    assert "Traceback" not in out and "process has died" not in out, out[-6000:]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    for topic in ("/odom", "/scan", "/cmd_vel", "/clock", "/goal_estimate", "/true_goal/name"):
        assert counts.get(topic, 0) > 0, f"bag {bag}: {counts}"


def test_two_robots_each_recognised_on_its_own(ros, colcon_ws, launcher):  # noqa: F811
    """Two namespaced stacks from one launch: both recognisers publish, each about its own robot
    (its own odometry frame, its own clock, and in the end its own robot's true goal)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from gr_drl_ros.nodes import qos

    goals = {"robot1": "G5", "robot2": "G4"}
    two = launcher("two_robots.launch.py", "world:=test_map", *(f"{ns}_goal:={g}" for ns, g in goals.items()))
    node = rclpy.create_node("two_robots_probe", context=ros.context)
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(node)
    latest: dict[str, JointState] = {}
    counts = {ns: 0 for ns in goals}

    def keep(ns):
        def cb(msg):
            latest[ns] = msg
            counts[ns] += 1
        return cb

    for ns in goals:
        node.create_subscription(JointState, f"/{ns}/{qos.GOAL_ESTIMATE}", keep(ns), qos.RELIABLE_QOS)

    def best(ns) -> str:
        m = latest[ns]
        return m.name[max(range(len(m.position)), key=lambda i: m.position[i])]

    try:
        assert spin_until(node, lambda: all(counts.values()), 240.0, executor=ex), \
            f"estimates per robot: {counts}\n{two.output()[-4000:]}"
        for ns in goals:
            m = latest[ns]
            assert m.header.frame_id == f"{ns}/odom", (ns, m.header)
            assert list(m.name) == TEST_MAP_GOALS and math.isclose(sum(m.position), 1.0, abs_tol=1e-6), m
        # each recogniser ends on its own robot's goal (the robots drive to different goals)
        ok = spin_until(node, lambda: all(best(ns) == g for ns, g in goals.items()), 240.0, executor=ex)
        assert ok, f"argmax {({ns: best(ns) for ns in goals})}, true {goals}, updates {counts}"
        topics = dict(node.get_topic_names_and_types())
        assert "/robot1/clock" in topics and "/robot2/clock" in topics, sorted(topics)
        assert not node.get_publishers_info_by_topic("/clock"), "a simulator published on the global /clock"
    finally:
        ex.remove_node(node)
        node.destroy_node()
    rc, leftover = two.stop()
    out = two.output()
    assert rc == 0 and not leftover, f"ros2 launch rc {rc}, left running: {leftover}\n{out[-4000:]}"
    assert "Traceback" not in out and "process has died" not in out, out[-6000:]


def test_replay_recognizer_launch_on_shipped_bag(ros, colcon_ws, launcher):  # noqa: F811
    """replay_recognizer.launch.py on a shipped bag: the live recogniser runs on the bag's data
    and time and ends on the bag's true goal; the recorded estimates play on /recorded/..."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from gr_drl_ros.nodes import qos

    bags = sorted(p.parent for p in (REPO / "bags").glob("*/metadata.yaml"))
    assert bags, f"no shipped bag under {REPO / 'bags'}"
    bag = bags[0]
    replay = launcher("replay_recognizer.launch.py", f"bag:={bag}")
    node = rclpy.create_node("replay_probe", context=ros.context)
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(node)
    live: list[JointState] = []
    recorded: list[JointState] = []
    true_goal: list[str] = []
    node.create_subscription(JointState, "/" + qos.GOAL_ESTIMATE, live.append, qos.RELIABLE_QOS)
    node.create_subscription(JointState, "/recorded/" + qos.GOAL_ESTIMATE, recorded.append, qos.RELIABLE_QOS)
    node.create_subscription(String, "/" + qos.TRUE_GOAL_NAME, lambda m: true_goal.append(m.data), qos.LATCHED_QOS)
    try:
        done = spin_until(node, lambda: "published" in replay.output() and live and true_goal, 300.0, executor=ex)
        assert done, f"live {len(live)}, recorded {len(recorded)}, true goal {true_goal}\n{replay.output()[-4000:]}"
        spin_until(node, lambda: False, 3.0, executor=ex)  # the last estimates in flight
    finally:
        ex.remove_node(node)
        node.destroy_node()
    last = live[-1]
    assert list(last.name) == TEST_MAP_GOALS and math.isclose(sum(last.position), 1.0, abs_tol=1e-6), last
    best = last.name[max(range(len(last.position)), key=lambda i: last.position[i])]
    assert best == true_goal[-1], f"{bag.name}: final live estimate {best}, true goal {true_goal[-1]}"
    assert recorded and list(recorded[-1].name) == list(last.name), len(recorded)

    def t(m):
        return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

    # observation times are the bag's (sim) times: the live run ends where the recorded one did
    assert abs(max(map(t, live)) - max(map(t, recorded))) <= 0.5, (max(map(t, live)), max(map(t, recorded)))
    rc, leftover = replay.stop()
    out = replay.output()
    assert rc == 0 and not leftover, f"ros2 launch rc {rc}, left running: {leftover}\n{out[-4000:]}"
    assert "Traceback" not in out and "process has died" not in out, out[-6000:]
