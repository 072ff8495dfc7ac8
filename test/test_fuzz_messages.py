"""Fuzzing the recogniser's inputs without DDS: generated nav_msgs/Odometry, sensor_msgs/LaserScan,
geometry_msgs/Twist and TwistStamped and geometry_msgs/PoseArray goal sets (non-finite, huge and
tiny fields, wrong scan lengths, odd stamps, empty and duplicate goal sets), built with the rclpy
message classes and taken through the calls recognizer_node's callbacks make: the conversions
(gr_drl_ros.nodes.conversions), the Bookkeeper (gr_drl_ros.core.bookkeeping), check_goals, the
observation filter and the Recognizer, with the shipped model.

Properties:
- nothing escapes but the documented refusals (a ValueError from the goal check or the update,
  which the node turns into a warning); every refusal and skip is one line naming what was wrong;
  every posterior is finite and sums to 1;
- good control steps with bad input between them (and bad steps, whose command repeats the last
  good one) give the same posteriors as the good steps alone, whenever the bad input gave no
  observation of its own; input the docs say is skipped (a non-finite pose or command, a scan of
  the wrong length, a refused goal set, odometry or scans between steps) must give none.

:class:`NodePath` mirrors RecognizerNode's ``_on_odom``, ``_on_scan``, ``_on_cmd``,
``_on_goals``/``_install_goals``, ``_restarted`` and ``_observe``; keep it in step with the node.
"""

from __future__ import annotations

import array
import math
from typing import Optional

import numpy as np
import torch
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")
from geometry_msgs.msg import Pose, PoseArray, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from gr_drl_ros import paths  # noqa: E402
from gr_drl_ros.core.bookkeeping import NS_PER_S, Bookkeeper, split_ns, stamp_ns  # noqa: E402
from gr_drl_ros.core.filters import FilterConfig, ObservationFilter  # noqa: E402
from gr_drl_ros.core.recognizer import Recognizer, RecognizerConfig, check_goals  # noqa: E402
from gr_drl_ros.core.td3 import load_policy  # noqa: E402
from gr_drl_ros.nodes.conversions import (odom_pose, odom_problem, scan_problem, scan_ranges,  # noqa: E402
                                          yaw_to_quaternion)

POLICY = load_policy(paths.default_model())
BEAMS = POLICY.spec.beams
CFG = RecognizerConfig()
GOALS = np.array([[3.6, 3.8], [4.0, 1.4], [4.0, -1.4], [3.6, -3.8], [0.4, 4.2]])
GOAL_IDS = ["G1", "G2", "G3", "G4", "G5"]
T0_NS, STEP_NS = 10 * NS_PER_S, NS_PER_S // 10
N_STEPS = 8
#: words one of which every refusal or skip text must hold (what was wrong)
NAMED = ("cmd_vel", "pose", "prev_cmd", "cmd", "scan", "stamp", "odometry", "observation time", "goal")

INT32 = (-(2**31), 2**31 - 1)
F64 = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320, -0.0, 0.0, 1e12, -1e12]),
                st.floats(allow_nan=True, allow_infinity=True), st.floats(-10, 10))
F32_EDGE = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, -0.0, 0.0]
F32 = st.one_of(st.sampled_from(F32_EDGE), st.floats(width=32, allow_nan=True, allow_infinity=True),
                st.floats(-10, 10, width=32))
STAMPS = st.one_of(
    st.tuples(st.integers(*INT32), st.integers(0, 2**32 - 1)),  # anything the message holds
    st.sampled_from([(0, 0), INT32[:1] + (0,), (INT32[1], 2**32 - 1), (-1, 999_999_999), (10, 10**9)]),
    st.integers(-30, N_STEPS + 30).map(lambda k: split_ns(T0_NS + k * STEP_NS // 2)),  # near the good steps
)


# ---- the node's message path ----------------------------------------------------------------------

class NodePath:
    """RecognizerNode's callbacks without the node: messages in, posteriors and refusals out."""

    def __init__(self, action_source: str = "cmd_vel", node_checks: bool = True):
        """``node_checks`` False: without the node's checks on the message before conversion,
        to test the bookkeeper's own rules behind them."""
        # posteriors are compared exactly, and torch's float sums depend on its thread count
        # (the critic's wide batches split differently): every path, the baseline's too, on one
        torch.set_num_threads(1)
        self.action_source = action_source
        self.node_checks = node_checks
        self.posts: list[tuple[int, np.ndarray]] = []
        self.n_goals: list[int] = []  # goals in force at each posterior
        self.texts: list[str] = []  # skips and refusals, as the node would log them
        self.restarts: list[str] = []
        self.rec: Optional[Recognizer] = None
        self.filter = ObservationFilter(FilterConfig())
        self.book = Bookkeeper(POLICY.spec, int(round(CFG.reorder_tolerance_s * NS_PER_S)), action_source,
                               on_observation=self._observe, on_skip=self._skip, on_restart=self._restart)
        self.book.set_known_goals(GOALS, GOAL_IDS)
        assert self._install(GOALS, GOAL_IDS, from_topic=False)

    def _install(self, goals, ids, from_topic: bool) -> bool:
        try:
            g, checked = check_goals(goals, ids)
            change = self.book.goal_set(g, None if from_topic else checked)
            if change is None:
                return False
            g, ids = change
            if self.rec is None:
                self.rec = Recognizer(POLICY, g, CFG, ids)
            else:
                self.rec.set_goals(g, ids)
        except ValueError as e:
            self.texts.append(f"candidate goals refused: {e}")
            return False
        return True

    def _skip(self, kind: str, text: str) -> None:
        self.texts.append(text)

    def _restart(self, reason: str) -> None:
        self.restarts.append(reason)
        if self.rec is not None:
            self.rec.reset()
        self.filter.reset()

    def _observe(self, stamp: int, obs) -> None:
        seen = obs if FilterConfig().passthrough else self.filter.apply(obs)
        if seen is None:
            return
        try:
            post = self.rec.update(seen)
        except ValueError as e:
            self.texts.append(f"observation not scored: {e}")
            return
        self.posts.append((stamp, post))
        self.n_goals.append(len(self.rec.goal_ids))

    def feed(self, msg) -> None:
        if self.node_checks and isinstance(msg, (Odometry, LaserScan)):
            # the node's own check on the message, before conversion (the same functions)
            problem = odom_problem(msg) if isinstance(msg, Odometry) else scan_problem(msg)
            if problem:
                kind = "odometry" if isinstance(msg, Odometry) else "scan"
                self.texts.append(f"{kind}: {problem} is not finite; skipped")
                return
        if isinstance(msg, Odometry):
            tw, st_ = msg.twist.twist, msg.header.stamp
            self.book.odometry(stamp_ns(st_.sec, st_.nanosec), odom_pose(msg), (tw.linear.x, tw.angular.z))
        elif isinstance(msg, LaserScan):
            self.book.scan(stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec), scan_ranges(msg))
        elif isinstance(msg, (Twist, TwistStamped)) and self.action_source != "cmd_vel":
            pass  # the node subscribes to no command topic then
        elif isinstance(msg, Twist):
            self.book.command(float(msg.linear.x), float(msg.angular.z))
        elif isinstance(msg, TwistStamped):
            st_ = msg.header.stamp
            self.book.command(float(msg.twist.linear.x), float(msg.twist.angular.z), stamp_ns(st_.sec, st_.nanosec))
        elif isinstance(msg, PoseArray):
            g = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)
            self._install(g, None, from_topic=True)
        else:
            raise TypeError(type(msg))


# ---- messages ------------------------------------------------------------------------------------

def _odom(stamp, x, y, q, v=0.0, w=0.0) -> Odometry:
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.header.frame_id = "odom"
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    m.twist.twist.linear.x, m.twist.twist.angular.z = v, w
    return m


def _scan(stamp, ranges, range_min=0.1, range_max=7.0) -> LaserScan:
    m = LaserScan()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.angle_min, m.angle_max, m.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 179
    m.range_min, m.range_max = range_min, range_max
    m.ranges = array.array("f", np.asarray(ranges, dtype=np.float32))  # as rclpy deserialises it
    return m


def _twist(v, w) -> Twist:
    m = Twist()
    m.linear.x, m.angular.z = v, w
    return m


def _twist_stamped(stamp, v, w) -> TwistStamped:
    m = TwistStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.twist.linear.x, m.twist.angular.z = v, w
    return m


def _goal_set(points) -> PoseArray:
    m = PoseArray()
    m.header.frame_id = "odom"
    for x, y in points:
        p = Pose()
        p.position.x, p.position.y = x, y
        p.orientation.w = 1.0
        m.poses.append(p)
    return m


def _good_steps() -> list[list]:
    """N_STEPS control steps, each [odom, scan, cmd_vel] with one stamp: a drive towards G3."""
    rng = np.random.default_rng(7)
    steps, x, y, yaw = [], -3.0, 0.0, 0.0
    for k in range(N_STEPS):
        stamp = split_ns(T0_NS + k * STEP_NS)
        v, w = float(rng.uniform(0.1, 0.5)), float(rng.uniform(-0.8, 0.8))
        steps.append([_odom(stamp, x, y, yaw_to_quaternion(yaw)), _scan(stamp, rng.uniform(0.4, 6.5, BEAMS)),
                      _twist(v, w)])
        x, y, yaw = x + 0.1 * v * math.cos(yaw), y + 0.1 * v * math.sin(yaw), yaw + 0.1 * w
    return steps


GOOD = _good_steps()


def _run(msgs, node_checks: bool = True) -> NodePath:
    path = NodePath(node_checks=node_checks)
    for m in msgs:
        path.feed(m)
    return path


BASELINE = _run([m for step in GOOD for m in step])
assert len(BASELINE.posts) == N_STEPS and not BASELINE.texts, BASELINE.texts


# ---- strategies ------------------------------------------------------------------------------------

@st.composite
def ranges(draw) -> np.ndarray:
    """Scan ranges: mostly the model's beam count, with hostile beams patched in."""
    n = draw(st.one_of(st.just(BEAMS), st.sampled_from([0, 1, BEAMS - 1, BEAMS + 1, 2 * BEAMS]), st.integers(0, 400)))
    r = np.random.default_rng(draw(st.integers(0, 2**16))).uniform(0.0, 8.0, n).astype(np.float32).astype(float)
    if n:
        for _ in range(draw(st.integers(0, 6))):
            r[draw(st.integers(0, n - 1))] = draw(F32)
        if draw(st.booleans()):
            r[:] = draw(F32)
    return r


@st.composite
def odoms(draw, stamp=None) -> Odometry:
    q = draw(st.one_of(st.floats(-4, 4).map(yaw_to_quaternion), st.tuples(F64, F64, F64, F64)))
    return _odom(draw(STAMPS) if stamp is None else stamp, draw(F64), draw(F64), q, draw(F64), draw(F64))


@st.composite
def scans(draw, stamp=None) -> LaserScan:
    lo, hi = draw(st.one_of(st.just((0.1, 7.0)), st.tuples(F32, F32)))
    return _scan(draw(STAMPS) if stamp is None else stamp, draw(ranges()), lo, hi)


NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])
#: a command with a non-finite linear.x or angular.z (documented: skipped)
BAD_CMD_VALUES = st.one_of(st.tuples(NONFINITE, F64), st.tuples(F64, NONFINITE))
BAD_TWISTS = BAD_CMD_VALUES.map(lambda vw: _twist(*vw))
BAD_TWISTS_STAMPED = st.builds(lambda s, vw: _twist_stamped(s, *vw), STAMPS, BAD_CMD_VALUES)
ANY_TWISTS = st.builds(_twist, F64, F64)
ANY_TWISTS_STAMPED = st.builds(_twist_stamped, STAMPS, F64, F64)
POINTS = st.lists(st.tuples(F64, F64), max_size=12)


@st.composite
def refused_goal_sets(draw) -> PoseArray:
    """Goal sets check_goals must refuse: empty, a non-finite goal, a goal given twice."""
    kind = draw(st.sampled_from(["empty", "nonfinite", "duplicate"]))
    pts = [tuple(p) for p in GOALS[: draw(st.integers(1, len(GOALS)))]]
    if kind == "empty":
        pts = []
    elif kind == "nonfinite":
        pts.insert(draw(st.integers(0, len(pts))), draw(st.one_of(st.tuples(NONFINITE, F64), st.tuples(F64, NONFINITE))))
    else:
        pts.insert(draw(st.integers(0, len(pts))), pts[draw(st.integers(0, len(pts) - 1))])
    return _goal_set(pts)


ANY_GOAL_SETS = st.one_of(refused_goal_sets(), POINTS.map(_goal_set), st.just(_goal_set(GOALS.tolist())))
ANY_MESSAGE = st.one_of(odoms(), scans(), ANY_TWISTS, ANY_TWISTS_STAMPED, ANY_GOAL_SETS)
#: single messages between good steps that the docs say give no observation and change nothing
NEUTRAL = st.one_of(odoms(), scans(), BAD_TWISTS, BAD_TWISTS_STAMPED, refused_goal_sets(),
                    st.just(_goal_set(GOALS.tolist())))  # the set in force, again


def _bad_by_docs(odom: Odometry, scan: LaserScan, cmd: Twist) -> bool:
    """Whether docs/recognizer.md says this step is skipped: a non-finite pose (position or
    orientation) or command, or a scan of another beam count than the model's that the command
    is paired with (the scan of the odometry's stamp). A scan with a non-finite range limit is
    skipped as a message, so it is not paired at all: the command then pairs with the latest
    good scan before it, whatever its beam count (a fuzzed case: NaN range_min and no ranges)."""
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    same_stamp = (scan.header.stamp.sec, scan.header.stamp.nanosec) == (odom.header.stamp.sec, odom.header.stamp.nanosec)
    return not all(math.isfinite(v) for v in (p.x, p.y, o.x, o.y, o.z, o.w, cmd.linear.x, cmd.angular.z)) \
        or same_stamp and len(scan.ranges) != BEAMS and not scan_problem(scan)


@st.composite
def bad_steps(draw, after: int) -> tuple[list, bool]:
    """A step of odd odometry and scan (one stamp, or each its own) whose command repeats the last
    good one (so the previous command is what it is without the step), or is non-finite."""
    stamp = draw(STAMPS)
    odom = draw(odoms(stamp=stamp if draw(st.booleans()) else None))
    scan = draw(scans(stamp=stamp if draw(st.booleans()) else None))
    last = GOOD[after][2]
    cmd = draw(st.one_of(st.just(_twist(last.linear.x, last.angular.z)), BAD_TWISTS))
    return [odom, scan, cmd], _bad_by_docs(odom, scan, cmd)


# ---- properties --------------------------------------------------------------------------------------

def _check_outputs(path: NodePath) -> None:
    for text in path.texts:
        assert text and "\n" not in text, text
        assert any(w in text for w in NAMED), text
    for (_, post), n in zip(path.posts, path.n_goals):
        assert post.shape == (n,) and np.all(np.isfinite(post)), post
        assert abs(float(post.sum()) - 1.0) < 1e-9, post


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(ANY_MESSAGE, min_size=1, max_size=12), st.booleans(), st.sampled_from(["cmd_vel", "odom_twist"]))
def test_any_message_stream_gives_finite_posteriors_or_named_refusals(msgs, good_first, action_source):
    """Any mix of hostile messages, on their own or after good steps, with either action
    source: no exception escapes."""
    path = NodePath(action_source)
    for m in ([m for step in GOOD[:3] for m in step] if good_first else []) + msgs:
        path.feed(m)
    path.book.flush()
    _check_outputs(path)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_bad_input_between_good_steps_changes_no_posterior(data):
    """Single messages that give no observation (odometry or scans between steps, non-finite
    commands, refused or repeated goal sets) leave every later posterior as it was."""
    inserts = data.draw(st.dictionaries(st.integers(0, N_STEPS - 2), st.lists(NEUTRAL, min_size=1, max_size=3),
                                        min_size=1, max_size=3))
    msgs = []
    for k, step in enumerate(GOOD):
        msgs += step + inserts.get(k, [])
    path = _run(msgs)
    _check_outputs(path)
    assert not path.restarts[1:], path.restarts  # the first is the goal set's install
    assert [s for s, _ in path.posts] == [s for s, _ in BASELINE.posts], (path.texts, path.restarts)
    for (_, got), (_, want) in zip(path.posts, BASELINE.posts):
        np.testing.assert_array_equal(got, want)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_a_bad_step_between_good_steps_is_skipped_and_changes_no_posterior(data):
    """A step with odd odometry/scan: if the docs say it is skipped, or it gave no observation
    of its own, it is named in a refusal and every later good posterior is as without it."""
    after = data.draw(st.integers(0, N_STEPS - 2))
    bad, bad_by_docs = data.draw(bad_steps(after))
    path = NodePath()
    for m in [m for step in GOOD[: after + 1] for m in step] + bad + GOOD[after + 1][:2]:
        path.feed(m)
    # the next odometry has settled the bad step's command: did it give an observation or a restart?
    extra = len(path.posts) != after + 1 or bool(path.restarts[1:])
    for m in [GOOD[after + 1][2]] + [m for step in GOOD[after + 2:] for m in step]:
        path.feed(m)
    _check_outputs(path)
    if bad_by_docs:
        assert not extra, ("a step the docs say is skipped changed the observer", path.restarts, path.texts)
    if extra:
        return  # an odd but valid step (a huge pose, an old stamp): scored, finite, checked above
    assert path.texts, "a skipped step was not reported"
    assert not path.restarts[1:], path.restarts
    assert [s for s, _ in path.posts] == [s for s, _ in BASELINE.posts], path.texts
    for (_, got), (_, want) in zip(path.posts, BASELINE.posts):
        np.testing.assert_array_equal(got, want)


def test_a_refused_observation_with_an_old_stamp_restarts_nothing():
    """Found by the test above: a NaN-pose step stamped far before the last update restarted
    the observer (time "went back"), zeroing the scores, before it was refused as invalid."""
    stale = split_ns(T0_NS - 10 * NS_PER_S)
    bad = [_odom(stale, math.nan, math.nan, (0.0, 0.0, 0.0, 1.0)), _scan(stale, np.full(BEAMS, 3.0)),
           _twist(GOOD[2][2].linear.x, GOOD[2][2].angular.z)]
    # the bookkeeper's own rule, behind the node's check (which refuses a NaN pose first)
    path = _run([m for step in GOOD[:3] for m in step] + bad + [m for step in GOOD[3:] for m in step],
                node_checks=False)
    assert path.restarts == ["a new goal set"], path.restarts
    assert any("pose=(nan, nan" in t for t in path.texts), path.texts
    for (_, got), (_, want) in zip(path.posts, BASELINE.posts, strict=True):
        np.testing.assert_array_equal(got, want)


def test_odom_twist_a_non_finite_odometry_with_an_old_stamp_restarts_nothing():
    """The same with ``action_source: odom_twist``, where the time rules see each odometry:
    a NaN-pose odometry stamped far back restarted the observer and cost the next observation."""
    def odoms(path, ks):
        for k in ks:
            path.feed(GOOD[k][1])
            st_ = GOOD[k][0].header.stamp
            path.feed(_odom((st_.sec, st_.nanosec), *odom_pose(GOOD[k][0])[:2],
                            yaw_to_quaternion(odom_pose(GOOD[k][0])[2]), GOOD[k][2].linear.x, GOOD[k][2].angular.z))

    # the bookkeeper's own rule, behind the node's check (which refuses a NaN pose first)
    want, got = NodePath("odom_twist", node_checks=False), NodePath("odom_twist", node_checks=False)
    odoms(want, range(N_STEPS))
    odoms(got, range(4))
    got.feed(_odom(split_ns(T0_NS - 10 * NS_PER_S), math.nan, math.nan, (0.0, 0.0, 0.0, 1.0)))
    odoms(got, range(4, N_STEPS))
    assert got.restarts == ["a new goal set"], got.restarts
    assert any("non-finite pose (nan, nan" in t for t in got.texts), got.texts
    assert len(want.posts) == N_STEPS - 1
    for (s1, p1), (s2, p2) in zip(got.posts, want.posts, strict=True):
        assert s1 == s2
        np.testing.assert_array_equal(p1, p2)
