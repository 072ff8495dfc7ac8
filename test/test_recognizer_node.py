"""``recognizer_node`` as its own process over DDS (loopback, own domain id).

- Estimates equal the core run on the same observations; bad inputs published at the node
  (NaN/Inf poses, empty and wrong-length scans, out-of-order stamps, non-finite commands,
  empty/duplicated/non-finite goal sets) are skipped with a warning and it stays correct.
- A goal set on ``candidate_goals`` mid-run takes effect; observations before any goal set
  are skipped; time going back resets; live parameters are validated; a bad model exits 2.
- With the shipped model: sim_node + navigator_node + recognizer_node, the final argmax is
  the goal the navigator drives to.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState, LaserScan
from visualization_msgs.msg import MarkerArray

from gr_drl_ros import paths

from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.conversions import quaternion_to_yaw, sec_to_stamp, stamp_to_sec, yaw_to_quaternion
from gr_drl_ros.core.recognizer import Observation, Recognizer, RecognizerConfig
from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.core.td3 import TD3, TD3Config, load_policy
from ros_helpers import spin_until

TEST_GOALS = np.array([[3.6, 3.8], [4.0, 1.4], [4.0, -1.4], [3.6, -3.8], [0.4, 4.2]])
TEST_IDS = ["G1", "G2", "G3", "G4", "G5"]


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "random.pt"
    TD3(StateSpec(), TD3Config(hidden1=64, hidden2=48), seed=5).save(path)
    return path


class Observer:
    """The test's side of the graph: publishes the inputs, collects the outputs."""

    def __init__(self, ros, stamped: bool = False):
        self.node = rclpy.create_node("recognizer_test", context=ros.context)
        self.ex = SingleThreadedExecutor(context=ros.context)
        self.ex.add_node(self.node)
        n = self.node
        self.odom = n.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
        self.scan = n.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
        # one participant cannot have a Twist and a TwistStamped publisher on one topic
        self.cmd = None if stamped else n.create_publisher(Twist, qos.CMD_VEL, qos.RELIABLE_QOS)
        self.goals = n.create_publisher(PoseArray, qos.CANDIDATE_GOALS, qos.LATCHED_QOS)
        self.est: list[JointState] = []
        self.best: list[PoseStamped] = []
        self.markers: list[MarkerArray] = []
        n.create_subscription(JointState, qos.GOAL_ESTIMATE, self.est.append, qos.RELIABLE_QOS)
        n.create_subscription(PoseStamped, qos.GOAL_ESTIMATE_BEST, self.best.append, qos.RELIABLE_QOS)
        n.create_subscription(MarkerArray, qos.GOAL_ESTIMATE_MARKERS, self.markers.append, qos.RELIABLE_QOS)

    def spin_until(self, pred, timeout: float) -> bool:
        return spin_until(self.node, pred, timeout, executor=self.ex)

    def connected(self, timeout: float = 30.0, prime: bool = True) -> bool:
        n = self.node
        return self.spin_until(lambda: n.count_subscribers(qos.CMD_VEL) > 0 and n.count_subscribers(qos.ODOM) > 0
                               and n.count_publishers(qos.GOAL_ESTIMATE) > 0
                               and n.count_subscribers(qos.SCAN) > 0, timeout) and (not prime or self.prime(timeout))

    def prime(self, timeout: float = 30.0) -> bool:
        """Discovery is not symmetric: repeat a step far in the future until the node answers,
        so that every publisher is matched; the test's first real step (time going back by
        more than the reorder tolerance) then resets the recogniser."""
        deadline = time.time() + timeout
        t = 1e4
        while time.time() < deadline:
            t += 0.1  # a fresh stamp each try: the node gives one estimate per stamp
            self.send_state(t, (0.0, 0.0, 0.0), np.full(180, 5.0))
            self.spin_until(lambda: False, 0.05)
            self.send_cmd(0.1, 0.0)
            if self.spin_until(lambda: len(self.est) > 0, 1.0):
                self.est.clear()
                self.best.clear()
                self.markers.clear()
                return True
        return False

    def send_state(self, t: float, pose, ranges, frame: str = "odom", twist=(0.0, 0.0), scan_first=False,
                   quat=None, range_max: float = 7.0) -> None:
        o = Odometry()
        o.twist.twist.linear.x, o.twist.twist.angular.z = float(twist[0]), float(twist[1])
        sec_to_stamp(t, o.header.stamp)
        o.header.frame_id, o.child_frame_id = frame, "base_link"
        o.pose.pose.position.x, o.pose.pose.position.y = float(pose[0]), float(pose[1])
        q = yaw_to_quaternion(float(pose[2])) if math.isfinite(pose[2]) else (0.0, 0.0, math.nan, math.nan)
        q = q if quat is None else quat
        (o.pose.pose.orientation.x, o.pose.pose.orientation.y, o.pose.pose.orientation.z,
         o.pose.pose.orientation.w) = q
        s = LaserScan()
        sec_to_stamp(t, s.header.stamp)
        s.header.frame_id = "base_scan"
        s.angle_min, s.angle_max = -math.pi / 2, math.pi / 2
        s.angle_increment = math.pi / max(len(ranges) - 1, 1)
        s.range_min, s.range_max = 0.1, range_max
        s.ranges = [float(r) for r in ranges]
        if scan_first:  # odom_twist pairs odometry k with the scan of step k - 1: send it first
            self.scan.publish(s)
            self.spin_until(lambda: False, 0.1)
            self.odom.publish(o)
        else:
            self.odom.publish(o)
            self.scan.publish(s)

    def send_cmd(self, v: float, w: float) -> None:
        m = Twist()
        m.linear.x, m.angular.z = float(v), float(w)
        self.cmd.publish(m)

    def send_goals(self, goals) -> None:
        m = PoseArray()
        m.header.frame_id = "odom"
        for x, y in goals:
            p = Pose()
            p.position.x, p.position.y = float(x), float(y)
            p.orientation.w = 1.0
            m.poses.append(p)
        self.goals.publish(m)


class NodeModel:
    """What recognizer_node should compute, built on the core (the node's pairing rules)."""

    def __init__(self, policy, goals, ids, cfg=RecognizerConfig()):
        self.rec = Recognizer(policy, goals, cfg, ids)
        self.prev = (0.0, 0.0)
        self.spec = policy.spec

    def step(self, t, pose, ranges, cmd, ok: bool = True):
        yaw = quaternion_to_yaw(*yaw_to_quaternion(pose[2]))
        r = np.asarray(np.float32(ranges), dtype=np.float64)
        r = np.where((r < 0.1) | (r > 7.0), np.inf, r)
        post = None
        if ok:
            post = self.rec.update(Observation(t, (pose[0], pose[1], yaw), r, self.prev, cmd))
        self.prev = (min(max(cmd[0], 0.0), self.spec.v_max), min(max(cmd[1], -1.0), 1.0))
        return post


def stream(n: int, seed: int = 0, t0: float = 0.0):
    rng = np.random.default_rng(seed)
    for k in range(n):
        pose = (float(rng.uniform(-4, 0)), float(rng.uniform(-2, 2)), float(rng.uniform(-3, 3)))
        ranges = rng.uniform(0.3, 6.9, 180)
        cmd = (float(rng.uniform(0, 0.5)), float(rng.uniform(-1, 1)))
        yield t0 + 0.1 * k, pose, ranges, cmd


def lockstep(obs: Observer, t, pose, ranges, cmd, expect_estimate: bool = True, timeout: float = 15.0,
             node=None, warning: str = "", **state):
    """Send one step; wait for its estimate, or (a rejected step) for the node's warning."""
    before = len(obs.est)
    seen = node.output().count(warning) if node is not None else 0
    obs.send_state(t, pose, ranges, **state)
    # the command must be paired with this step's odom and scan: let them arrive first
    obs.spin_until(lambda: False, 0.2)
    obs.send_cmd(*cmd)
    if expect_estimate:
        assert obs.spin_until(lambda: len(obs.est) > before, timeout), f"no estimate for the step at t={t:.2f}"
        return obs.est[-1]
    if node is not None:
        assert obs.spin_until(lambda: node.output().count(warning) > seen, timeout), \
            (warning, node.output()[-2000:])
        assert len(obs.est) == before
    return None


def check(est: JointState, post: np.ndarray, ids, t: float):
    assert list(est.name) == list(ids)
    assert stamp_to_sec(est.header.stamp) == pytest.approx(t, abs=1e-6)
    assert est.header.frame_id == "odom"
    np.testing.assert_allclose(np.array(est.position), post, rtol=1e-6, atol=1e-9)
    assert abs(sum(est.position) - 1.0) < 1e-9


def start_node(ros, model_path, *params: str):
    args = ["--ros-args", "-p", f"model:={model_path}"]
    for p in params:
        args += ["-p", p]
    return ros.start("recognizer_node", *args)


def test_estimates_match_the_core_and_bad_inputs_do_not_kill_it(ros, model_path):
    node = start_node(ros, model_path)
    obs = Observer(ros)
    assert obs.connected(), node.output()
    policy = load_policy(model_path)
    model = NodeModel(policy, TEST_GOALS, TEST_IDS)
    steps = list(stream(40, seed=1))

    def good(k):
        t, pose, ranges, cmd = steps[k]
        post = model.step(t, pose, ranges, cmd)
        check(lockstep(obs, t, pose, ranges, cmd), post, TEST_IDS, t)

    for k in range(5):
        good(k)
    # these random scans look noisy to the laser check: the node says once that it filters them
    assert obs.spin_until(lambda: "looks noisy" in node.output(), 10), node.output()[-2000:]
    assert node.output().count("looks noisy") == 1 and "median over 9 beams before pooling" in node.output()
    # the best pose and the markers of the last estimate (same stamp: the topics are separate,
    # so a late message of the priming step may still arrive) follow its posterior
    st = obs.est[-1].header.stamp
    at = lambda h: (h.stamp.sec, h.stamp.nanosec) == (st.sec, st.nanosec)  # noqa: E731
    last_best = lambda: [m for m in obs.best if at(m.header)]  # noqa: E731
    last_markers = lambda: [a for a in obs.markers if a.markers and at(a.markers[-1].header)]  # noqa: E731
    assert obs.spin_until(lambda: last_best() and last_markers(), 10)
    b = int(np.argmax(obs.est[-1].position))
    assert (last_best()[-1].pose.position.x, last_best()[-1].pose.position.y) == tuple(TEST_GOALS[b])
    spheres = [m for m in last_markers()[-1].markers if m.ns == "goal_estimate"]
    texts = [m.text for m in last_markers()[-1].markers if m.ns == "goal_estimate_text"]
    assert len(spheres) == 5 and texts[b].startswith(TEST_IDS[b])
    assert max(spheres, key=lambda m: m.scale.x).id == b

    k = 5
    bad_inputs = [  # (label, pose, ranges, text in the warning, message fields)
        # fields are checked on the message, before conversion: odometry (and its command) skipped
        ("NaN pose", (math.nan, 0.0, 0.0), None, "pose.pose.position.x = nan is not finite", {}),
        ("Inf pose", (0.0, math.inf, 0.0), None, "pose.pose.position.y = inf is not finite", {}),
        ("NaN yaw", (0.0, 0.0, math.nan), None, "pose.pose.orientation.z = nan is not finite", {}),
        # converted, this quaternion gives a finite yaw (3 pi / 4): it used to be scored
        ("Inf quaternion", None, None, "pose.pose.orientation.z = inf is not finite",
         {"quat": (0.0, 0.0, math.inf, 1.0)}),
        ("90-beam scan", None, np.full(90, 3.0), "scan has 90 beams", {}),
        ("empty scan", None, np.zeros(0), "scan has 0 beams", {}),
    ]
    for label, bpose, branges, text, fields in bad_inputs:
        t, pose, ranges, cmd = steps[k]
        bpose = pose if bpose is None else bpose
        branges = ranges if branges is None else branges
        lockstep(obs, t, bpose, branges, cmd, expect_estimate=False, node=node, warning=text, **fields)
        model.step(t, bpose, branges, cmd, ok=False)  # skipped, but the command was seen
        good(k)  # the same stamp again, now with good data
        k += 1
    # a non-finite command: skipped, and it does not become the previous command
    n_before = len(obs.est)
    obs.send_cmd(math.nan, 0.0)
    assert obs.spin_until(lambda: "cmd_vel (linear.x, angular.z) = (nan, 0.0)" in node.output(), 15)
    good(k)
    k += 1
    assert len(obs.est) == n_before + 1
    # an out-of-order stamp (older than the last update by 0.05 s): skipped
    t_old = steps[k - 1][0] - 0.05
    lockstep(obs, t_old, steps[k][1], steps[k][2], steps[k][3], expect_estimate=False, node=node,
             warning="out-of-order observation")
    model.step(t_old, steps[k][1], steps[k][2], steps[k][3], ok=False)
    good(k + 1)
    k += 2
    # bad goal sets on the topic are refused; the old set stays
    for goals, text in ((np.zeros((0, 2)), "empty"), (np.array([[1.0, 1.0], [1.0, 1.0]]), "same position"),
                        (np.array([[1.0, math.nan], [2.0, 2.0]]), "not finite")):
        obs.send_goals(goals)
        assert obs.spin_until(lambda: text in node.output(), 15), (text, node.output()[-2000:])
        good(k)
        k += 1
    assert node.alive()
    # time far back (a looping bag): the recogniser resets and starts over
    model = NodeModel(policy, TEST_GOALS, TEST_IDS)
    for t, pose, ranges, cmd in stream(3, seed=9, t0=0.0):
        post = model.step(t, pose, ranges, cmd)
        check(lockstep(obs, t, pose, ranges, cmd), post, TEST_IDS, t)
    assert "time went back" in node.output()
    # a goal set on the topic mid-run takes effect at once (ids kept where positions match)
    new_goals = np.array([[4.0, 1.4], [-2.0, 3.0], [2.0, -4.0]])
    obs.send_goals(new_goals)
    assert obs.spin_until(lambda: "3 candidate goals from topic" in node.output(), 15), node.output()[-2000:]
    model = NodeModel(policy, new_goals, ["G2", "P2", "P3"])
    for t, pose, ranges, cmd in stream(4, seed=3, t0=100.0):
        post = model.step(t, pose, ranges, cmd)
        check(lockstep(obs, t, pose, ranges, cmd), post, ["G2", "P2", "P3"], t)
    assert node.alive()


def test_no_goal_set_yet_then_goals_from_topic(ros, model_path):
    node = start_node(ros, model_path, "goals:=[]", "goal_ids:=[]")
    obs = Observer(ros)
    assert obs.connected(prime=False), node.output()
    steps = list(stream(8, seed=2))
    # four steps: under load a best-effort scan can come late or not at all, and a command
    # waiting for its scan is settled only by the next odometry (a CI run saw two steps give
    # no observation to warn about)
    for t, pose, ranges, cmd in steps[:4]:
        lockstep(obs, t, pose, ranges, cmd, expect_estimate=False)
    assert obs.spin_until(lambda: "before any candidate goal set" in node.output(), 10), node.output()
    assert obs.est == []
    obs.send_goals(TEST_GOALS[:2])
    assert obs.spin_until(lambda: "2 candidate goals from topic" in node.output(), 15), node.output()
    assert obs.prime()
    model = NodeModel(load_policy(model_path), TEST_GOALS[:2], ["P1", "P2"])
    for t, pose, ranges, cmd in steps[4:]:
        post = model.step(t, pose, ranges, cmd)
        check(lockstep(obs, t, pose, ranges, cmd), post, ["P1", "P2"], t)


def test_live_parameters_are_validated_and_take_effect(ros, model_path):
    node = start_node(ros, model_path)
    obs = Observer(ros)
    assert obs.connected(), node.output()
    client = AsyncParameterClient(obs.node, "recognizer_node")
    assert client.wait_for_services(timeout_sec=30.0)

    def set_params(**kw):
        fut = client.set_parameters([Parameter(k, value=v) for k, v in kw.items()])
        assert obs.spin_until(fut.done, 15)
        return fut.result().results

    for bad, word in (({"measure": "kl"}, "measure"), ({"observability": 0.0}, "observability"),
                      ({"noise": "pink"}, "noise"), ({"prior": [1.0, 2.0]}, "prior"), ({"prior": "heavy"}, "prior"),
                      ({"goals": [1.0, 2.0, 1.0]}, "pairs"), ({"goal_ids": ["a", "b"]}, "goal ids"),
                      ({"filter_mode": "burst"}, "mode"), ({"score_floor": -1.0}, "score_floor"),
                      ({"distance_weight": -1.0}, "distance_weight"), ({"advantage_weight": -1.0}, "advantage_weight")):
        res = set_params(**bad)
        assert not res[0].successful and word in res[0].reason, (bad, res[0].reason)
    res = set_params(model="/tmp/other.pt")
    assert not res[0].successful
    # every parameter has a value, so a request for all of them (what `ros2 param dump` sends) answers
    names = ["prior", "measure", "goals", "observability", "model"]
    fut = client.get_parameters(names)
    assert obs.spin_until(fut.done, 15)
    assert len(fut.result().values) == len(names)
    assert set_params(prior=[1.0, 1.0, 1.0, 1.0, 2.0])[0].successful
    assert set_params(prior=[])[0].successful  # back to uniform
    assert set_params(measure="likelihood", sigma=0.5, temperature=2.0, score_floor=3.0,
                      distance_weight=3.0)[0].successful
    model = NodeModel(load_policy(model_path), TEST_GOALS, TEST_IDS,
                      RecognizerConfig(measure="likelihood", sigma=0.5, temperature=2.0, score_floor=3.0,
                                       distance_weight=3.0))
    # a new measure restarts the scores, not the robot; the first step goes back in time from
    # the priming step, which restarts the robot's stream too (prev_cmd (0, 0))
    for t, pose, ranges, cmd in stream(4, seed=4):
        post = model.step(t, pose, ranges, cmd)
        check(lockstep(obs, t, pose, ranges, cmd), post, TEST_IDS, t)
    # the critic's advantage added to maxutil's scores, live: the robot's stream goes on
    assert set_params(measure="maxutil", advantage_weight=1.5, temperature=0.05, distance_weight=0.0)[0].successful
    models = [NodeModel(load_policy(model_path), TEST_GOALS, TEST_IDS,
                        RecognizerConfig(measure="maxutil", sigma=0.5, temperature=0.05, score_floor=3.0,
                                         distance_weight=0.0, advantage_weight=w)) for w in (1.5, 0.0)]
    for m in models:
        m.prev = model.prev
    for t, pose, ranges, cmd in stream(4, seed=6, t0=5.0):
        post, without = (m.step(t, pose, ranges, cmd) for m in models)
        check(lockstep(obs, t, pose, ranges, cmd), post, TEST_IDS, t)
    assert np.max(np.abs(post - without)) > 1e-3  # the term moved the posterior
    # a lower observability delivers fewer estimates than commands
    assert set_params(observability=0.5)[0].successful
    n0 = len(obs.est)
    for t, pose, ranges, cmd in stream(10, seed=5, t0=10.0):
        lockstep(obs, t, pose, ranges, cmd, expect_estimate=False)
        obs.spin_until(lambda: False, 0.1)  # the command before the next odometry: one observation each
    obs.spin_until(lambda: len(obs.est) - n0 >= 5, 10)
    assert len(obs.est) - n0 == 5
    assert node.alive()


def test_parameter_requests_that_broke_the_node_are_refused_or_harmless(ros, model_path):
    """Unsetting ``prior`` through the parameter services (rclpy undeclares a dynamically typed
    parameter set to NOT_SET, after which every later request failed) is refused, by set and by
    set-atomically; prior weights that are huge but finite (their sum overflowed: NaN
    posteriors) give the posterior of the same prior normalised."""
    node = start_node(ros, model_path)
    obs = Observer(ros)
    assert obs.connected(), node.output()
    client = AsyncParameterClient(obs.node, "recognizer_node")
    assert client.wait_for_services(timeout_sec=30.0)

    def done(fut):
        assert obs.spin_until(fut.done, 15)
        return fut.result()

    unset = [Parameter("prior", Parameter.Type.NOT_SET)]
    r = done(client.set_parameters(unset)).results[0]
    assert not r.successful and "cannot be unset" in r.reason, r.reason
    r = done(client.set_parameters_atomically(unset)).result
    assert not r.successful and "cannot be unset" in r.reason, r.reason
    r = done(client.set_parameters([Parameter("temperature", value=2.0)])).results[0]
    assert r.successful, r.reason  # later requests still work
    names = done(client.list_parameters(["prior"], 1)).result.names
    assert "prior" in names
    huge = [1e308, 1e308, 1.0, 1.0, 1.0]
    r = done(client.set_parameters([Parameter("prior", value=huge)])).results[0]
    assert r.successful, r.reason
    model = NodeModel(load_policy(model_path), TEST_GOALS, TEST_IDS,
                      RecognizerConfig(temperature=2.0, prior=(1.0, 1.0, 1e-308, 1e-308, 1e-308)))
    for t, pose, ranges, cmd in stream(3, seed=8):
        post = model.step(t, pose, ranges, cmd)
        est = lockstep(obs, t, pose, ranges, cmd)
        assert np.all(np.isfinite(est.position)), list(est.position)
        check(est, post, TEST_IDS, t)
    assert node.alive() and "Traceback" not in node.output()


def test_goal_set_size_is_bounded(ros, model_path):
    """A goal set above ``max_goals`` is refused before anything of its size is built (100,000
    poses made the node allocate a G x G matrix and die, and die again on every restart: the
    topic is latched); the old set stays. A large accepted set costs linear work per update
    and markers for only the most likely goals."""
    node = start_node(ros, model_path, "max_goals:=500")
    obs = Observer(ros)
    assert obs.connected(), node.output()
    rng = np.random.default_rng(4)
    obs.send_goals(rng.uniform(-50, 50, (100_000, 2)))
    assert obs.spin_until(lambda: "100000 goals, more than max_goals=500" in node.output(), 60), \
        node.output()[-2000:]
    steps = list(stream(4, seed=12))
    est = lockstep(obs, *steps[0])
    assert node.alive() and list(est.name) == TEST_IDS
    big = rng.uniform(-50, 50, (400, 2))
    obs.send_goals(big)
    assert obs.spin_until(lambda: "400 candidate goals from topic" in node.output(), 60), node.output()[-2000:]
    obs.markers.clear()
    est = lockstep(obs, *steps[1])
    assert len(est.name) == 400 and abs(sum(est.position) - 1.0) < 1e-9
    # the markers of this estimate (those of the previous one, on their own topic, may arrive late)
    stamp = (est.header.stamp.sec, est.header.stamp.nanosec)
    of_est = lambda: [a for a in obs.markers if a.markers and (a.markers[0].header.stamp.sec,  # noqa: E731
                                                               a.markers[0].header.stamp.nanosec) == stamp]
    assert obs.spin_until(lambda: bool(of_est()), 10)
    m = of_est()[-1].markers
    assert m[0].action == m[0].DELETEALL and len(m) == 1 + 2 * 50
    shown = sorted({k.id for k in m[1:]})
    top = sorted(np.argsort(-np.asarray(est.position), kind="stable")[:50].tolist())
    assert shown == top  # the 50 most likely goals
    assert node.alive() and "Traceback" not in node.output()


def test_odom_twist_action_source(ros, model_path):
    """The action is the twist of odometry k, taken in the state of odometry k - 1."""
    node = start_node(ros, model_path, "action_source:=odom_twist")
    obs = Observer(ros)
    n = obs.node
    assert obs.spin_until(lambda: n.count_subscribers(qos.ODOM) > 0 and n.count_subscribers(qos.SCAN) > 0
                          and n.count_publishers(qos.GOAL_ESTIMATE) > 0, 30), node.output()
    steps = list(stream(12, seed=6))
    policy = load_policy(model_path)
    # discovery is not symmetric: repeat the first step until the node answers the second
    deadline = time.time() + 30
    base = 1e4
    while not obs.est and time.time() < deadline:
        base += 10.0  # fresh stamps each try: the node gives one estimate per stamp
        for t, pose, ranges, cmd in steps[:2]:
            obs.send_state(base + t, pose, ranges, twist=cmd, scan_first=True)
            obs.spin_until(lambda: False, 0.1)
        obs.spin_until(lambda: bool(obs.est), 1.0)
    assert obs.est, node.output()
    # restart cleanly: time going back resets, then every step k > 0 gives one estimate
    rec = Recognizer(policy, TEST_GOALS, RecognizerConfig(), TEST_IDS)
    base = 50.0
    obs.est.clear()
    for k, (t, pose, ranges, cmd) in enumerate(steps):
        obs.send_state(base + t, pose, ranges, twist=cmd, scan_first=True)
        if k == 0:
            obs.spin_until(lambda: False, 0.2)
            continue
        assert obs.spin_until(lambda: len(obs.est) >= k, 15), (k, node.output()[-1500:])
        tp, pp, rp, cp = steps[k - 1]
        yaw = quaternion_to_yaw(*yaw_to_quaternion(pp[2]))
        r = np.asarray(np.float32(rp), dtype=np.float64)
        post = rec.update(Observation(base + tp, (pp[0], pp[1], yaw), r, cp, cmd))
        check(obs.est[-1], post, TEST_IDS, base + tp)
    assert node.alive()


@pytest.mark.parametrize("content, text", [(None, "not found"), (b"not a checkpoint", "not a readable")])
def test_bad_model_fails_at_start_with_one_clear_line(ros, tmp_path, content, text):
    path = tmp_path / "bad.pt"
    if content is not None:
        path.write_bytes(content)
    node = start_node(ros, path)
    deadline = time.time() + 60
    while node.alive() and time.time() < deadline:
        time.sleep(0.1)
    assert not node.alive()
    assert node.proc.returncode == 2
    lines = [ln for ln in node.output().splitlines() if "recognizer_node: error" in ln]
    assert len(lines) == 1 and text in lines[0] and "Traceback" not in node.output()


# ---- the full graph with the shipped model --------------------------------------------------

def test_full_graph_final_argmax_is_the_true_goal(ros):
    """sim_node + navigator_node + recognizer_node as separate processes with the shipped model;
    the navigator drives to each test-map goal in turn (a fresh graph per goal, so every run
    starts in the start region); the last estimate's argmax is the true goal (``likelihood``
    with the plain sum, the setting for a robot driven by the shipped actor)."""
    model = paths.default_model()
    load_policy(model)  # the shipped model must exist and load
    for gi, goal in enumerate(TEST_IDS):
        sim = ros.start("sim_node", "--ros-args", "-p", "world:=test_map", "-p", "real_time_factor:=0.001",
                        "-p", f"seed:={gi}", name=f"sim_{goal}")
        nav = ros.start("navigator_node", "--ros-args", "-p", f"model:={model}", "-p", "world:=test_map",
                        "-p", f"goal_name:={goal}", "-p", "use_sim_time:=true", name=f"nav_{goal}")
        # the observed robot is the shipped actor: the measure the docs give for that case
        # (the default's own figures on this robot are the matrix's `self` row, not a test)
        rec = ros.start("recognizer_node", "--ros-args", "-p", f"model:={model}", "-p", "use_sim_time:=true",
                        "-p", "measure:=likelihood", "-p", "forgetting:=0.0", name=f"rec_{goal}")
        obs = Observer(ros)
        n = obs.node
        try:
            # every node subscribed before the simulator runs (the sim starts almost paused)
            assert obs.spin_until(lambda: n.count_subscribers(qos.SCAN) >= 2 and n.count_subscribers(qos.CMD_VEL) >= 2
                                  and n.count_publishers(qos.CMD_VEL) >= 2 and n.count_publishers(qos.ODOM) >= 2
                                  and n.count_publishers(qos.GOAL_ESTIMATE) >= 1, 60), \
                (sim.output()[-800:], nav.output()[-800:], rec.output()[-800:])
            client = AsyncParameterClient(n, "sim_node")
            assert client.wait_for_services(timeout_sec=30.0)
            fut = client.set_parameters([Parameter("real_time_factor", value=1.0)])
            assert obs.spin_until(fut.done, 30) and fut.result().results[0].successful
            reached = f"goal {goal} reached"
            assert obs.spin_until(lambda: reached in nav.output() or not (sim.alive() and nav.alive() and rec.alive()),
                                  240), (goal, nav.output()[-1500:], rec.output()[-1500:])
            assert sim.alive() and nav.alive() and rec.alive(), (sim.output()[-800:], rec.output()[-800:])
            assert reached in nav.output()
            count = len(obs.est)
            obs.spin_until(lambda: len(obs.est) > count + 2, 10)  # the last steps' estimates
            assert len(obs.est) > 20, rec.output()[-1500:]
            last = obs.est[-1]
            assert list(last.name) == TEST_IDS
            assert abs(sum(last.position) - 1.0) < 1e-9
            assert TEST_IDS[int(np.argmax(last.position))] == goal, (goal, [round(p, 3) for p in last.position])
            assert "Traceback" not in rec.output()
        finally:
            n.destroy_node()
            for p in (rec, nav, sim):
                p.stop()


def test_latest_estimate_is_latched_and_diagnostics_say_what_happened(ros, model_path):
    """A subscriber that starts after the last estimate still reads it (goal_estimate/latest),
    and /diagnostics carries the update rate, latency, goal set size, denoising, skips and the
    publishers each input subscription has matched."""
    from diagnostic_msgs.msg import DiagnosticArray

    node = start_node(ros, model_path)
    obs = Observer(ros)
    diags: list = []
    obs.node.create_subscription(DiagnosticArray, qos.DIAGNOSTICS, diags.append, qos.RELIABLE_QOS)
    assert obs.connected(), node.output()
    for t, pose, ranges, cmd in stream(4, seed=3, t0=20.0):
        lockstep(obs, t, pose, ranges, cmd)
    obs.send_cmd(math.nan, 0.0)  # one refused input, counted by reason
    last = obs.est[-1]
    late_node = rclpy.create_node("late_subscriber", context=ros.context)
    obs.ex.add_node(late_node)
    late: list = []
    late_node.create_subscription(JointState, qos.GOAL_ESTIMATE_LATEST, late.append, qos.LATCHED_QOS)
    assert obs.spin_until(lambda: bool(late), 10.0), "the latched estimate did not reach a late subscriber"
    assert list(late[-1].name) == list(last.name) and list(late[-1].position) == list(last.position)
    assert late[-1].header.stamp == last.header.stamp

    def fields():
        return {kv.key: kv.value for kv in diags[-1].status[0].values} if diags else {}

    assert obs.spin_until(lambda: "skipped_cmd" in fields(), 10.0), (fields(), node.output()[-1500:])
    f = fields()
    assert f["goals"] == "5" and int(f["updates_total"]) >= len(obs.est) == 4
    # the steps after the first (a restart, which drops what was prepared) were prepared ahead
    # from their odometry and scan, before their command came
    assert int(f["updates_prepared"]) >= 3, f
    assert f["measure"] == RecognizerConfig().measure  # the node's default, as the diagnostics report it
    assert f["scan_denoise_active"] in ("true", "false") and int(f["skipped_cmd"]) >= 1
    assert "latency_ms_max" in f and diags[-1].status[0].name.endswith("goal recognition")
    # one matched publisher per input: the observer's (the middleware's count, not the graph's)
    assert {k: v for k, v in f.items() if k.startswith("publishers_matched_")} == {
        "publishers_matched_odom": "1", "publishers_matched_scan": "1", "publishers_matched_cmd_vel": "1",
        "publishers_matched_candidate_goals": "1"}, f
    second = late_node.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
    assert obs.spin_until(lambda: fields().get("publishers_matched_scan") == "2", 10.0), fields()
    late_node.destroy_publisher(second)
    assert obs.spin_until(lambda: fields().get("publishers_matched_scan") == "1", 10.0), fields()
    assert node.alive()


def test_an_input_without_a_matching_publisher_is_named_with_the_likely_cause(ros, model_path):
    """Stamped commands for a plain-Twist subscription, and no scan at all: after a few seconds
    the node warns about each, naming the topic and what to change, and keeps running."""
    from geometry_msgs.msg import TwistStamped

    node = start_node(ros, model_path)
    n = rclpy.create_node("wrong_inputs", context=ros.context)
    n.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
    n.create_publisher(TwistStamped, qos.CMD_VEL, qos.RELIABLE_QOS)  # the node expects Twist
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(n)
    want = ("'/cmd_vel' has 1 publisher (geometry_msgs/msg/TwistStamped) but none matched this subscription "
            "(geometry_msgs/msg/Twist)", "set the parameter enable_stamped_cmd_vel to true",
            "no publisher on '/scan'", "remap it with --ros-args -r scan:=THE_TOPIC")
    deadline = time.time() + 30
    while not all(w in node.output() for w in want) and time.time() < deadline:
        ex.spin_once(timeout_sec=0.1)
    out = node.output()
    assert all(w in out for w in want), out[-3000:]
    assert "'/odom'" not in out  # matched: nothing to say about it
    assert node.alive()
    ex.shutdown()


def test_stamped_commands_pair_by_their_stamp(ros, model_path):
    """enable_stamped_cmd_vel: a TwistStamped command gives the estimate of its own stamp."""
    from geometry_msgs.msg import TwistStamped

    node = start_node(ros, model_path, "enable_stamped_cmd_vel:=true")
    obs = Observer(ros, stamped=True)
    stamped = obs.node.create_publisher(TwistStamped, qos.CMD_VEL, qos.RELIABLE_QOS)
    n = obs.node
    assert obs.spin_until(lambda: n.count_subscribers(qos.ODOM) > 0 and n.count_subscribers(qos.CMD_VEL) > 0
                          and n.count_publishers(qos.GOAL_ESTIMATE) > 0, 30), node.output()
    steps = list(stream(3, seed=8, t0=30.0))

    def send(t, cmd):
        m = TwistStamped()
        sec_to_stamp(t, m.header.stamp)
        m.twist.linear.x, m.twist.angular.z = float(cmd[0]), float(cmd[1])
        stamped.publish(m)

    deadline = time.time() + 30
    base = 1e4
    while not obs.est and time.time() < deadline:  # until every publisher is matched
        base += 10.0
        obs.send_state(base, (0.0, 0.0, 0.0), np.full(180, 5.0))
        obs.spin_until(lambda: False, 0.1)
        send(base, (0.1, 0.0))
        obs.spin_until(lambda: bool(obs.est), 1.0)
    assert obs.est, node.output()[-1500:]
    obs.est.clear()
    # every state first, then the commands: each pairs with the odometry and scan of its own
    # stamp (a plain Twist would pair all three with the latest odometry: one estimate)
    for t, pose, ranges, _ in steps:
        obs.send_state(t + 1e5, pose, ranges)
        obs.spin_until(lambda: False, 0.05)
    obs.spin_until(lambda: False, 0.3)
    for t, _, _, cmd in steps:
        send(t + 1e5, cmd)
        obs.spin_until(lambda: False, 0.05)
    assert obs.spin_until(lambda: len(obs.est) >= 3, 15), (len(obs.est), node.output()[-1500:])
    assert [stamp_to_sec(e.header.stamp) for e in obs.est] == pytest.approx([t + 1e5 for t, _, _, _ in steps], abs=1e-6)
    assert node.alive()


def test_pose_from_tf_gives_the_estimates_of_odometry(ros, model_path):
    """pose_source tf: the transform odom -> base_link on /tf stands in for the odometry topic
    (same stamps, same poses: the same estimates as the core computes)."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    node = start_node(ros, model_path, "pose_source:=tf")
    obs = Observer(ros)
    tf_pub = obs.node.create_publisher(TFMessage, qos.TF, qos.TF_QOS)
    n = obs.node
    assert obs.spin_until(lambda: n.count_subscribers(qos.TF) > 0 and n.count_subscribers(qos.CMD_VEL) > 0
                          and n.count_subscribers(qos.SCAN) > 0 and n.count_publishers(qos.GOAL_ESTIMATE) > 0,
                          30), node.output()

    def send(t, pose, ranges, cmd, child="base_link"):
        tf = TransformStamped()
        sec_to_stamp(t, tf.header.stamp)
        tf.header.frame_id, tf.child_frame_id = "odom", child
        tf.transform.translation.x, tf.transform.translation.y = float(pose[0]), float(pose[1])
        (tf.transform.rotation.x, tf.transform.rotation.y, tf.transform.rotation.z,
         tf.transform.rotation.w) = yaw_to_quaternion(float(pose[2]))
        tf_pub.publish(TFMessage(transforms=[tf]))
        s = LaserScan()
        sec_to_stamp(t, s.header.stamp)
        s.header.frame_id = "base_scan"
        s.angle_min, s.angle_max = -math.pi / 2, math.pi / 2
        s.angle_increment = math.pi / (len(ranges) - 1)
        s.range_min, s.range_max = 0.1, 7.0
        s.ranges = [float(r) for r in ranges]
        obs.scan.publish(s)
        obs.spin_until(lambda: False, 0.2)
        obs.send_cmd(*cmd)

    deadline, base = time.time() + 30, 1e4
    while not obs.est and time.time() < deadline:  # until every publisher is matched
        base += 1.0
        send(base, (0.0, 0.0, 0.0), np.full(180, 5.0), (0.1, 0.0))
        obs.spin_until(lambda: bool(obs.est), 1.0)
    assert obs.est, node.output()[-1500:]
    obs.est.clear()
    model = NodeModel(load_policy(model_path), TEST_GOALS, TEST_IDS)
    for k, (t, pose, ranges, cmd) in enumerate(stream(4, seed=11)):
        send(t, pose, ranges, cmd)
        assert obs.spin_until(lambda: len(obs.est) > k, 15), node.output()[-1500:]
        check(obs.est[-1], model.step(t, pose, ranges, cmd), TEST_IDS, t)
    # a transform of another frame is not the robot's pose: no estimate for it
    send(5.0, (1.0, 1.0, 0.0), np.full(180, 5.0), (0.1, 0.0), child="base_scan")
    obs.spin_until(lambda: False, 1.0)
    assert len(obs.est) == 4 and node.alive()


@pytest.mark.parametrize("executable, param", [
    ("recognizer_node", "measure:=5"), ("recognizer_node", "temperature:=abc"), ("recognizer_node", "sigma:=-1.0"),
    ("navigator_node", "goal_tolerance:=abc"), ("sim_node", "rate_hz:=fast")])
def test_a_bad_start_up_parameter_is_one_line_and_exit_2(ros, model_path, executable, param):
    """Every node refuses a bad -p NAME:=VALUE the same way: one line naming the parameter, exit 2."""
    extra = ["-p", f"model:={model_path}"] if executable != "sim_node" else []
    node = ros.start(executable, "--ros-args", *extra, "-p", param)
    deadline = time.time() + 60
    while node.alive() and time.time() < deadline:
        time.sleep(0.1)
    out = node.output()
    assert not node.alive() and node.proc.returncode == 2, out[-1500:]
    assert "Traceback" not in out and param.split(":=")[0] in out, out[-1500:]


def test_cached_goal_markers_are_the_markers_built_anew():
    """``GoalMarkers`` builds its messages once per goal set and changes only stamp, size,
    colour and text: every array it gives equals one built from nothing, with few goals and
    with more than are shown (the top ones change from estimate to estimate)."""
    from std_msgs.msg import Header

    from gr_drl_ros.nodes.recognizer_outputs import GoalMarkers, goal_markers
    from gr_drl_ros.nodes.recognizer_params import MAX_MARKER_GOALS

    rng = np.random.default_rng(7)
    for n in (3, MAX_MARKER_GOALS + 7):
        goals, ids = rng.uniform(-5, 5, (n, 2)), [f"goal{i}" for i in range(n)]
        cached = GoalMarkers(goals, ids)
        for k in range(6):
            header = Header(frame_id="odom")
            header.stamp.sec, header.stamp.nanosec = k, 1000 * k
            post = rng.dirichlet(np.ones(n))
            got, fresh = cached.array(header, post, k == 0), goal_markers(header, goals, ids, post, k == 0)
            assert got == fresh, (n, k)
            assert len(got.markers) == 2 * min(n, MAX_MARKER_GOALS) + (k == 0 or n > MAX_MARKER_GOALS)
            best = int(np.argmax(post))
            assert f"goal{best} {post[best]:.2f}" in [m.text for m in got.markers]
            sphere = next(m for m in got.markers if m.ns == "goal_estimate" and m.id == best)
            assert sphere.header == header and sphere.type == sphere.SPHERE and sphere.action == sphere.ADD
            assert (sphere.pose.position.x, sphere.pose.position.y) == tuple(goals[best])
            assert sphere.scale.x == pytest.approx(0.2 + 0.6 * post[best])
            assert (sphere.color.r, sphere.color.b) == pytest.approx((post[best], 1.0 - post[best]))
