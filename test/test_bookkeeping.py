"""The observer's bookkeeping (gr_drl_ros/core/bookkeeping.py) on hand-made streams: pairing of
commands with odometry and scans whatever their arrival order, the time rules (out of order,
restart, duplicate stamps), stamped commands, odom_twist, goal ids and goal-set restarts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gr_drl_ros.core.bookkeeping import (MAX_PENDING, NS_PER_S, Bookkeeper, split_ns, stamp_ns,
                                         topic_goal_ids)
from gr_drl_ros.core.state import StateSpec

SPEC = StateSpec()
MS = 1_000_000


class Log:
    """A bookkeeper whose outputs are recorded in order."""

    def __init__(self, action_source="cmd_vel", tol_s=0.5):
        self.out, self.skips, self.restarts = [], [], []
        self.events = []
        self.book = Bookkeeper(SPEC, int(tol_s * NS_PER_S), action_source, on_observation=self._obs,
                               on_skip=self._skip, on_restart=self._restart)

    def _obs(self, stamp, obs):
        self.out.append((stamp, obs))
        self.events.append(("obs", stamp))

    def _skip(self, kind, text):
        self.skips.append((kind, text))
        self.events.append(("skip", kind))

    def _restart(self, reason):
        self.restarts.append(reason)
        self.events.append(("restart", reason))

    @property
    def stamps(self):
        return [s for s, _ in self.out]


def ranges(k: int) -> np.ndarray:
    """A scan that says which step it is (its first beam)."""
    r = np.full(SPEC.beams, 5.0)
    r[0] = 0.5 + 0.01 * k
    return r


def pose(k: int) -> tuple:
    return (0.1 * k, 0.0, 0.0)


def cmd(k: int) -> tuple:
    return (0.05 * (k % 5), 0.1 * (k % 3) - 0.1)


def step_events(k: int, order: str, t_ns: int | None = None) -> list:
    """One control step's messages in an arrival order: 'o', 's', 'c' letters."""
    t = k * 100 * MS if t_ns is None else t_ns
    ev = {"o": ("odom", t, pose(k)), "s": ("scan", t, ranges(k)), "c": ("cmd", cmd(k))}
    return [ev[ch] for ch in order]


def feed(log: Log, events) -> None:
    b = log.book
    for e in events:
        if e[0] == "odom":
            b.odometry(e[1], e[2], e[3] if len(e) > 3 else (0.0, 0.0))
        elif e[0] == "scan":
            b.scan(e[1], e[2])
        elif e[0] == "cmd":
            b.command(*e[1], **({"stamp": e[2]} if len(e) > 2 else {}))


def expected(n: int):
    """What n steps give: step k's pose and scan, the previous step's clamped command, k's command."""
    out, prev = [], (0.0, 0.0)
    for k in range(n):
        out.append((k * 100 * MS, pose(k), ranges(k)[0], prev, cmd(k)))
        c = cmd(k)
        prev = (min(max(c[0], 0.0), SPEC.v_max), min(max(c[1], -SPEC.omega_max), SPEC.omega_max))
    return out


def as_rows(log: Log):
    return [(s, tuple(o.pose), float(o.ranges[0]), tuple(o.prev_cmd), tuple(o.cmd)) for s, o in log.out]


@pytest.mark.parametrize("order", ["osc", "ocs", "soc"])
def test_every_arrival_order_of_a_step_gives_the_same_observations(order):
    """A command that arrives before the scan of its step (a zero-latency controller) waits
    for that scan; the receive order within a step does not change the observations. (An
    unstamped command that overtakes the odometry it answers cannot be told from an answer to
    the odometry before: stamped commands are for that.)"""
    log = Log()
    for k in range(6):
        feed(log, step_events(k, order))
    log.book.flush()
    assert as_rows(log) == expected(6), order
    assert log.skips == []


def test_mixed_arrival_orders_equal_the_in_order_stream():
    rng = np.random.default_rng(3)
    orders = ["osc", "ocs", "soc"]
    for trial in range(20):
        log = Log()
        for k in range(10):
            feed(log, step_events(k, orders[rng.integers(3)]))
        log.book.flush()
        assert as_rows(log) == expected(10), trial


def test_a_command_waiting_for_its_scan_takes_the_last_scan_when_the_next_odometry_comes():
    log = Log()
    feed(log, step_events(0, "osc") + step_events(1, "oc"))  # scan 1 lost
    assert len(log.out) == 1  # step 1 waits for its scan
    feed(log, step_events(2, "osc"))
    assert log.stamps == [0, 100 * MS, 200 * MS]
    assert float(log.out[1][1].ranges[0]) == ranges(0)[0]  # the latest scan not newer than step 1
    assert float(log.out[2][1].ranges[0]) == ranges(2)[0]


def test_a_newer_scan_settles_a_waiting_command():
    log = Log()
    feed(log, step_events(0, "osc") + [("odom", 100 * MS, pose(1)), ("cmd", cmd(1)), ("scan", 150 * MS, ranges(9))])
    assert log.stamps == [0, 100 * MS]
    assert float(log.out[1][1].ranges[0]) == ranges(0)[0]  # 150 ms is newer than the step


def test_unstamped_burst_gives_one_observation_per_stamp():
    """Three queued commands after one odometry: one observation; the others become the
    previous command in turn (issue 15: never two estimates for one observation stamp)."""
    log = Log()
    feed(log, step_events(0, "osc") + [("odom", 100 * MS, pose(1)), ("scan", 100 * MS, ranges(1)),
                                       ("cmd", cmd(1)), ("cmd", cmd(2)), ("cmd", cmd(3))])
    feed(log, step_events(4, "osc"))
    assert log.stamps == [0, 100 * MS, 400 * MS]
    assert [k for k, _ in log.skips] == ["duplicate", "duplicate"]
    assert tuple(log.out[1][1].cmd) == cmd(1)
    c3 = cmd(3)
    assert tuple(log.out[2][1].prev_cmd) == (c3[0], c3[1])  # the last command before step 4


def test_out_of_order_is_skipped_and_time_going_back_restarts():
    log = Log(tol_s=0.5)
    for k in range(5):
        feed(log, step_events(k, "osc"))
    feed(log, step_events(9, "osc", t_ns=300 * MS))  # 0.1 s older than the last: skipped
    assert [k for k, _ in log.skips] == ["order"] and "out-of-order observation" in log.skips[0][1]
    feed(log, step_events(5, "osc", t_ns=500 * MS))
    assert log.stamps[-1] == 500 * MS and log.restarts == []
    feed(log, step_events(6, "osc", t_ns=0))  # 0.5 s back is more than... no: exactly the tolerance
    assert log.skips[-1][0] == "order"
    feed(log, step_events(7, "osc", t_ns=-10 * MS))  # 0.51 s back: a restart, prev_cmd (0, 0)
    assert len(log.restarts) == 1 and "time went back" in log.restarts[0]
    assert log.stamps[-1] == -10 * MS and tuple(log.out[-1][1].prev_cmd) == (0.0, 0.0)
    assert log.events[-2][0] == "restart" and log.events[-1] == ("obs", -10 * MS)
    feed(log, step_events(8, "osc", t_ns=90 * MS))  # the next step's prev_cmd is step 7's command
    c7 = cmd(7)
    assert tuple(log.out[-1][1].prev_cmd) == (max(c7[0], 0.0), c7[1])


def test_bad_observations_are_skipped_with_a_reason_and_the_same_stamp_may_come_again():
    log = Log()
    feed(log, step_events(0, "osc"))
    log.book.odometry(100 * MS, (math.nan, 0.0, 0.0))
    log.book.scan(100 * MS, ranges(1))
    log.book.command(*cmd(1))
    assert log.skips[-1][0] == "invalid" and "pose=(nan, 0.0, 0.0) is not finite" in log.skips[-1][1]
    log.book.scan(100 * MS, np.zeros(90))
    feed(log, step_events(1, "oc"))  # now its odometry is good, but the latest scan has 90 beams
    assert log.skips[-1][0] == "invalid" and "scan has 90 beams" in log.skips[-1][1]
    feed(log, step_events(1, "osc"))  # good data for the same stamp: taken (nothing was given out for it)
    assert log.stamps == [0, 100 * MS]
    log.book.command(math.inf, 0.0)
    assert log.skips[-1] == ("cmd", "cmd_vel (linear.x, angular.z) = (inf, 0.0) is not finite; skipped")
    feed(log, step_events(2, "osc"))
    c1 = cmd(1)
    assert tuple(log.out[-1][1].prev_cmd) == (max(c1[0], 0.0), c1[1])  # the bad command is not prev_cmd


def test_commands_before_any_odometry_wait_and_become_prev_cmd():
    log = Log()
    log.book.command(0.3, 0.2)
    assert log.skips[0][0] == "waiting"
    feed(log, step_events(0, "osc"))
    assert tuple(log.out[0][1].prev_cmd) == (0.3, 0.2)


def test_stamped_commands_pair_by_their_own_stamp():
    """A TwistStamped pairs with the odometry and the scan of its stamp, wherever it arrives."""
    log = Log()
    msgs = []
    for k in range(4):
        t = k * 100 * MS
        msgs += [("odom", t, pose(k)), ("scan", t, ranges(k))]
    # the commands arrive late and in a burst, each stamped with its step
    msgs += [("cmd", cmd(k), k * 100 * MS) for k in range(3)]
    feed(log, msgs)
    assert log.stamps == [0, 100 * MS, 200 * MS]
    assert [float(o.ranges[0]) for _, o in log.out] == [ranges(k)[0] for k in range(3)]
    assert [tuple(o.pose) for _, o in log.out] == [pose(k) for k in range(3)]
    # a command stamped ahead of the data waits until odometry and scan reach its stamp
    log.book.command(*cmd(5), stamp=450 * MS)
    assert len(log.out) == 3
    feed(log, [("odom", 500 * MS, pose(5))])
    assert len(log.out) == 3  # the scan stream has not reached 450 ms yet
    feed(log, [("scan", 500 * MS, ranges(5))])
    assert log.stamps[-1] == 300 * MS and float(log.out[-1][1].ranges[0]) == ranges(3)[0]


def test_waiting_observations_are_bounded():
    log = Log()
    feed(log, step_events(0, "osc"))
    for k in range(1, MAX_PENDING + 3):
        log.book.command(*cmd(k), stamp=k * 100 * MS)  # no data ever reaches these stamps
    assert len(log.book._pending) == MAX_PENDING
    assert len(log.skips) == 2 and all(k == "duplicate" for k, _ in log.skips)  # all pair with step 0's odometry


def test_odom_twist_pairs_odometry_k_with_the_state_of_k_minus_1():
    log = Log("odom_twist")
    tw = [(0.1 * k, 0.05 * k) for k in range(5)]
    for k in range(5):
        t = k * 100 * MS
        log.book.scan(t, ranges(k))
        log.book.odometry(t, pose(k), tw[k])
    assert log.stamps == [k * 100 * MS for k in range(4)]
    for k, (_, o) in enumerate(log.out):
        assert tuple(o.pose) == pose(k) and float(o.ranges[0]) == ranges(k)[0]
        assert tuple(o.prev_cmd) == tw[k] and tuple(o.cmd) == tw[k + 1]
    log.book.odometry(350 * MS, pose(9), (0.0, 0.0))  # older than the previous odometry: skipped
    assert log.skips[-1][0] == "order" and "out-of-order odometry" in log.skips[-1][1]
    log.book.odometry(400 * MS, pose(9), (0.0, 0.0))  # the same stamp again
    assert log.skips[-1][0] == "duplicate"
    log.book.scan(-NS_PER_S, ranges(7))
    log.book.odometry(-NS_PER_S, pose(7), (0.3, 0.0))  # far back: restart, no observation yet
    assert "odometry time went back" in log.restarts[-1] and len(log.out) == 4
    log.book.scan(-NS_PER_S + 100 * MS, ranges(8))
    log.book.odometry(-NS_PER_S + 100 * MS, pose(8), (0.2, 0.0))
    assert log.stamps[-1] == -NS_PER_S and float(log.out[-1][1].ranges[0]) == ranges(7)[0]
    assert tuple(log.out[-1][1].prev_cmd) == (0.3, 0.0) and tuple(log.out[-1][1].cmd) == (0.2, 0.0)


def test_goal_sets_match_known_ids_and_restart_only_when_changed():
    known = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    assert topic_goal_ids(np.array([[3.0, 4.0005], [9.0, 9.0]]), known, ["A", "B", "C"]) == ["B", "P2"]
    assert topic_goal_ids(np.array([[3.0, 4.002]]), known, ["A", "B", "C"]) == ["P1"]  # 2 mm: no match
    assert topic_goal_ids(np.array([[1.0, 2.0]]), known, None) == ["G1"]
    # two new goals within 1 mm of one known goal would share its id: all P<i>
    assert topic_goal_ids(np.array([[1.0, 2.0], [1.0, 2.0004]]), known, ["A", "B", "C"]) == ["P1", "P2"]
    log = Log()
    log.book.set_known_goals(known, ["A", "B", "C"])
    g, ids = log.book.goal_set(known[:2])
    assert ids == ["A", "B"] and np.array_equal(g, known[:2])
    n = len(log.restarts)
    assert log.book.goal_set(known[:2]) is None and len(log.restarts) == n  # the same set: no restart
    # a waiting observation belongs to the old set: it is given out before the restart
    feed(log, step_events(0, "osc") + step_events(1, "oc"))
    assert log.book.goal_set(known) is not None
    assert log.events[-2:] == [("obs", 100 * MS), ("restart", "a new goal set")]
    feed(log, step_events(2, "osc"))
    assert tuple(log.out[-1][1].prev_cmd) == (0.0, 0.0)  # a new goal set zeroes prev_cmd


@pytest.mark.parametrize("sec, nsec", [(0, 0), (1, 999_999_999), (-3, 5), (2**31 - 1, 999_999_999)])
def test_stamps_in_integer_nanoseconds_round_trip(sec, nsec):
    assert split_ns(stamp_ns(sec, nsec)) == (sec, nsec)


def test_bad_construction():
    with pytest.raises(ValueError, match="action_source 'joy'"):
        Bookkeeper(SPEC, 0, "joy")
    with pytest.raises(ValueError, match="must be >= 0"):
        Bookkeeper(SPEC, -1)


def test_after_time_goes_back_a_command_waits_for_the_scan_of_its_new_stamp():
    """Scans from before a restart are newer than the new stamps: they do not count as the
    scan stream having reached the command's step."""
    log = Log()
    for k in range(3):
        feed(log, step_events(k, "osc", t_ns=100 * NS_PER_S + k * 100 * MS))
    feed(log, step_events(3, "ocs", t_ns=0))  # the command before its scan, just after a restart
    assert log.stamps[-1] == 0 and float(log.out[-1][1].ranges[0]) == ranges(3)[0]
    assert log.skips == [] and len(log.restarts) == 1


def test_the_next_state_is_the_state_the_next_command_is_scored_in():
    """``next_state``: once odometry and scan of one stamp are in and nothing waits, the pose,
    scan and previous command the next plain command's observation will have; else None."""
    log = Log()
    b = log.book
    assert b.next_state() is None
    for k in range(1, 4):
        b.odometry(k * 100 * MS, pose(k))
        assert b.next_state() is None  # the scan of this step is not in yet
        b.scan(k * 100 * MS, ranges(k))
        nxt = b.next_state()
        b.command(*cmd(k))
        obs = log.out[-1][1]
        assert nxt[0] == obs.pose and nxt[1] is obs.ranges and tuple(nxt[2]) == tuple(obs.prev_cmd)
    b.odometry(400 * MS, pose(4))
    b.command(*cmd(4))  # before its scan: it waits
    b.scan(350 * MS, ranges(4))
    assert b._pending and b.next_state() is None
    assert Log("odom_twist").book.next_state() is None
