"""The observer's bookkeeping: from a stream of odometry, scans and commands to observations.

One pure class, :class:`Bookkeeper`, used message by message by both ``recognizer_node`` (live)
and ``evaluate bag`` (offline, in the recorder's receive order), so that the two give the same
observations. It owns every rule about time and pairing; the recogniser only scores.

Stamps are integer nanoseconds (``sec * 10**9 + nanosec``), compared exactly.

Pairing (``action_source: cmd_vel``). A command has a reference time tau: its own stamp (a
stamped command, ``geometry_msgs/TwistStamped``), or, for an unstamped ``geometry_msgs/Twist``,
the stamp of the latest odometry received before it (the state it answers). Its observation is
the odometry with the latest stamp <= tau, the scan with the latest stamp <= tau, the previous
command (clamped to the model's limits; (0, 0) at the start and after a restart) and the command;
the observation time is the odometry's stamp. The observation waits until the scan stream (and,
for a stamped command, the odometry stream) has reached tau: its latest message has a stamp
>= tau (if that message came before the command, at most the reorder tolerance newer: much
newer data is from before a restart), so that a command arriving before the scan of its own step (a fast controller)
is paired with that scan whatever the arrival order; it is settled without waiting for more
when the next odometry arrives (unstamped) or when :data:`MAX_PENDING` observations wait.

Time rules, on the observation time, against the last observation given out: older by at most
the reorder tolerance: skipped (out of order); older by more: time restarted (a looping bag,
a reset simulator), so the observer restarts and takes it; equal: skipped, so that no two
observations share a stamp (a burst of unstamped commands after one odometry gives one).

``action_source: odom_twist``: at odometry k the twist of k is the action taken in the state of
odometry k - 1 (its pose, the latest scan not newer than it, its twist as the previous command);
the observation time is the stamp of k - 1. The time rules then apply to the odometry stream.

A restart (time going back, or a new goal set through :meth:`Bookkeeper.goal_set`) zeroes the
previous command and calls ``on_restart``, where the caller resets its recogniser and filters.

Goal ids: a goal set from the topic takes the id of a known goal (the ``goals`` parameter)
within :data:`ID_MATCH_M` of it, else ``P<i>``; all ``P<i>`` if that would repeat an id.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from gr_drl_ros.core.observation import Observation
from gr_drl_ros.core.state import StateSpec

NS_PER_S = 1_000_000_000
#: topic goals closer than this (metres) to a known goal take that goal's id
ID_MATCH_M = 1e-3
#: recent odometry and scans kept to pair with (stamped commands, late commands)
HISTORY = 16
#: observations waiting for their scan at most; the oldest is then settled with what is there
MAX_PENDING = 4
ACTION_SOURCES = ("cmd_vel", "odom_twist")

#: why a message gave no observation (the ``kind`` of ``on_skip``)
SKIP_KINDS = ("cmd", "waiting", "noscan", "order", "duplicate", "invalid")


def stamp_ns(sec: int, nanosec: int) -> int:
    """A ``builtin_interfaces/Time`` (sec, nanosec) as integer nanoseconds."""
    return int(sec) * NS_PER_S + int(nanosec)


def split_ns(ns: int) -> tuple[int, int]:
    """Integer nanoseconds as (sec, nanosec), nanosec in [0, 10**9)."""
    return divmod(int(ns), NS_PER_S)


def ns_to_s(ns: int) -> float:
    """Integer nanoseconds as float seconds (for printing and the recogniser's ``t``)."""
    return ns / NS_PER_S


def topic_goal_ids(goals: np.ndarray, known: Optional[np.ndarray], known_ids: Optional[Sequence[str]]) -> list[str]:
    """Ids for a goal set from the topic: the id of the known goal within :data:`ID_MATCH_M`,
    else ``P<i>`` (1-based); all ``P<i>`` if that would repeat an id.

    Args:
        goals: (G, 2) the new goal set.
        known: (K, 2) the known goals (the ``goals`` parameter), or None.
        known_ids: their K ids (None: ``G1..GK``).
    """
    g = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    k = np.zeros((0, 2)) if known is None else np.asarray(known, dtype=np.float64).reshape(-1, 2)
    kid = list(known_ids) if known_ids else [f"G{i + 1}" for i in range(len(k))]
    ids = []
    for i, (x, y) in enumerate(g):
        if len(k):
            d = np.hypot(k[:, 0] - x, k[:, 1] - y)
            j = int(np.argmin(d))
            if d[j] < ID_MATCH_M:
                ids.append(kid[j])
                continue
        ids.append(f"P{i + 1}")
    return ids if len(set(ids)) == len(ids) else [f"P{i + 1}" for i in range(len(g))]


def _noop(*_args) -> None:
    return None


# what a skip or restart says, one text for the message-by-message and the bulk paths
TEXT_WAITING = "cmd_vel before any odometry: waiting for odom before recognising"


def _text_cmd(v: float, omega: float) -> str:
    return f"cmd_vel (linear.x, angular.z) = {(v, omega)} is not finite; skipped"


def _text_duplicate(t: int) -> str:
    return f"a second observation for stamp t={ns_to_s(t):.3f} s; skipped"


def _text_order(t: int, last: int) -> str:
    return (f"out-of-order observation: stamp {ns_to_s(t):.3f} s is older than the last update "
            f"({ns_to_s(last):.3f} s); skipped")


def _text_back(last: int, t: int) -> str:
    return f"time went back from {ns_to_s(last):.3f} s to {ns_to_s(t):.3f} s (a loop or a restart)"


class Bookkeeper:
    """Odometry, scans and commands in, :class:`Observation` out (see the module docstring).

    Args:
        spec: the model's state spec (beam count, command limits for the clamp).
        reorder_tolerance_ns: see "Time rules" in the module docstring.
        action_source: ``cmd_vel`` or ``odom_twist``.
        on_observation: called ``(stamp_ns, observation)`` for every observation, in order.
        on_skip: called ``(kind, text)`` when a message gives no observation (kinds in
            :data:`SKIP_KINDS`; ``text`` names the message and what was wrong).
        on_restart: called ``(reason)`` before the first observation of a restart.
    Raises:
        ValueError: an unknown action source or a negative tolerance.
    """

    def __init__(self, spec: StateSpec, reorder_tolerance_ns: int, action_source: str = "cmd_vel",
                 on_observation: Callable[[int, Observation], None] = _noop,
                 on_skip: Callable[[str, str], None] = _noop,
                 on_restart: Callable[[str], None] = _noop):
        if action_source not in ACTION_SOURCES:
            raise ValueError(f"action_source '{action_source}' is not one of {', '.join(ACTION_SOURCES)}")
        self.spec = spec
        self.reorder_tolerance_ns = reorder_tolerance_ns
        self.action_source = action_source
        self.on_observation, self.on_skip, self.on_restart = on_observation, on_skip, on_restart
        self._v_max, self._w_max, self._beams = float(spec.v_max), float(spec.omega_max), int(spec.beams)
        self._odoms: deque = deque(maxlen=HISTORY)  # (stamp_ns, pose, twist)
        self._scans: deque = deque(maxlen=HISTORY)  # (stamp_ns, ranges)
        self._pending: deque = deque()  # (tau_ns, odom or None, prev_cmd, cmd, (n_scans, n_odoms) then)
        self._n_scans = self._n_odoms = 0  # messages so far, to tell what arrived after a command
        self._known: Optional[np.ndarray] = None
        self._known_ids: Optional[list] = None
        self._goals: Optional[tuple] = None  # the goal set in force (goals, ids)
        self._prev_cmd = (0.0, 0.0)
        self._prev_odom: Optional[tuple] = None  # odom_twist: the odometry the next action starts from
        self._last_ns: Optional[int] = None

    @property
    def reorder_tolerance_ns(self) -> int:
        return self._tol

    @reorder_tolerance_ns.setter
    def reorder_tolerance_ns(self, value: int) -> None:
        if not int(value) >= 0:
            raise ValueError(f"reorder tolerance {value} ns must be >= 0")
        self._tol = int(value)

    @property
    def last_stamp_ns(self) -> Optional[int]:
        """Stamp of the last observation given out; None at the start and after a restart."""
        return self._last_ns

    def next_state(self) -> Optional[tuple]:
        """(pose, ranges, previous command) that the next plain command will be scored in, when
        that is already known (``cmd_vel``, nothing waiting, and the latest odometry and scan of
        one stamp: the usual step), else None; see :meth:`gr_drl_ros.core.recognizer.Recognizer.prepare`."""
        if self.action_source != "cmd_vel" or self._pending or not self._odoms or not self._scans:
            return None
        odom, scan = self._odoms[-1], self._scans[-1]
        return (odom[1], scan[1], self._prev_cmd) if odom[0] == scan[0] else None

    # ---- inputs ---------------------------------------------------------------------------

    def odometry(self, stamp: int, pose: Sequence[float], twist: Sequence[float] = (0.0, 0.0)) -> None:
        """One odometry message: ``pose`` (x, y, yaw), ``twist`` (v, omega)."""
        if self._pending:  # unstamped commands answer the odometry before this one: settle them
            self._settle(force_unstamped=True)
        odom = (stamp, pose, twist)
        self._odoms.append(odom)
        self._n_odoms += 1
        if self.action_source == "odom_twist":
            self._odom_twist(odom)
        elif self._pending:
            self._settle()

    def scan(self, stamp: int, ranges: np.ndarray) -> None:
        """One laser scan: ``ranges`` (beams,) in metres, inf = no return."""
        self._scans.append((stamp, ranges))
        self._n_scans += 1
        if self._pending:
            self._settle()

    def command(self, v: float, omega: float, stamp: Optional[int] = None) -> None:
        """One observed command (SI units); ``stamp`` for a stamped command, None for a
        plain ``Twist`` (paired with the latest odometry)."""
        if not (math.isfinite(v) and math.isfinite(omega)):
            self.on_skip("cmd", _text_cmd(v, omega))
            return
        prev, cmd = self._prev_cmd, (v, omega)
        self._prev_cmd = (min(max(v, 0.0), self._v_max), min(max(omega, -self._w_max), self._w_max))
        if stamp is None:
            if not self._odoms:
                self.on_skip("waiting", TEXT_WAITING)
                return
            odom = self._odoms[-1]
            scans = self._scans
            if not self._pending and scans and scans[-1][0] == odom[0]:  # the usual step: all here
                self._give(odom[0], odom[1], scans[-1][1], prev, cmd)
                return
            self._pending.append((odom[0], odom, prev, cmd, (self._n_scans, self._n_odoms)))
        else:
            self._pending.append((stamp, None, prev, cmd, (self._n_scans, self._n_odoms)))
        self._settle()

    def goal_set(self, goals: np.ndarray, ids: Optional[Sequence[str]] = None) -> Optional[tuple]:
        """A candidate goal set (the caller validates it first): ids from :func:`topic_goal_ids`
        when ``ids`` is None. If it differs from the set in force, waiting observations are
        settled first (they belong to the old set), then the observer restarts.

        Returns:
            (goals (G, 2), ids) when the set changed, else None.
        """
        g = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        ids = list(ids) if ids is not None else topic_goal_ids(g, self._known, self._known_ids)
        cur = self._goals
        if cur is not None and cur[0].shape == g.shape and np.array_equal(cur[0], g) and cur[1] == ids:
            return None
        self.flush()
        self._goals = (g, ids)
        self.restart("a new goal set")
        return g, ids

    def set_known_goals(self, goals: Optional[np.ndarray], ids: Optional[Sequence[str]]) -> None:
        """The goals whose ids topic goal sets take (the ``goals``/``goal_ids`` parameters)."""
        self._known = None if goals is None else np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        self._known_ids = list(ids) if ids else None

    def flush(self) -> None:
        """Settle every waiting observation with what has arrived (end of a bag, a new goal set)."""
        while self._pending:
            self._settle(force_unstamped=True, force_oldest=True)

    def restart(self, reason: str) -> None:
        """A new episode: the previous command is (0, 0), time starts over; ``on_restart``."""
        self._prev_cmd = (0.0, 0.0)
        self._prev_odom = None
        self._restart_time(reason)

    def _restart_time(self, reason: str) -> None:
        """Time starts over (the inputs that led here are kept); ``on_restart``."""
        self._last_ns = None
        self.on_restart(reason)

    # ---- pairing --------------------------------------------------------------------------

    def _settle(self, force_unstamped: bool = False, force_oldest: bool = False) -> None:
        """Give out the waiting observations whose streams have reached their time; with
        ``force_unstamped`` those of unstamped commands, with ``force_oldest`` the oldest one,
        and always the oldest beyond :data:`MAX_PENDING`, with what has arrived."""
        pending = self._pending
        while pending:
            tau, odom, prev, cmd, seen = pending[0]
            if odom is not None:
                ready = force_unstamped or self._reached(self._scans, self._n_scans, seen[0], tau)
            else:
                ready = self._reached(self._scans, self._n_scans, seen[0], tau) and \
                    self._reached(self._odoms, self._n_odoms, seen[1], tau)
            if not (ready or force_oldest or len(pending) > MAX_PENDING):
                return
            force_oldest = False
            pending.popleft()
            if odom is None:
                odom = _latest_at(self._odoms, tau)
                if odom is None:
                    self.on_skip("waiting", f"no odometry at or before the command's stamp "
                                            f"t={ns_to_s(tau):.3f} s; skipped")
                    continue
            scan = _latest_at(self._scans, tau)
            if scan is None:
                self.on_skip("noscan", f"no scan at or before t={ns_to_s(tau):.3f} s yet; skipping")
                continue
            self._give(odom[0], odom[1], scan[1], prev, cmd)

    def _reached(self, history: deque, n_now: int, n_then: int, tau: int) -> bool:
        """Whether a stream has reached time ``tau``: its latest stamp is at or just after it
        (within the reorder tolerance: much newer data is from before a restart), or a message
        at or after ``tau`` arrived since the command did."""
        if not history:
            return False
        s = history[-1][0]
        return s >= tau and (s - tau <= self._tol or n_now > n_then)

    def _odom_twist(self, odom: tuple) -> None:
        prev = self._prev_odom
        if prev is not None and odom[0] <= prev[0]:
            if not all(math.isfinite(v) for v in (*odom[1], *odom[2])):  # no scoreable use: restarts nothing
                self.on_skip("invalid", f"odometry at t={ns_to_s(odom[0]):.3f} s (not newer than the previous "
                                        f"one) has a non-finite pose {tuple(odom[1])} or twist {tuple(odom[2])}; "
                                        "skipped")
                return
            if odom[0] == prev[0]:
                self.on_skip("duplicate", f"odometry stamp t={ns_to_s(odom[0]):.3f} s repeated; skipped")
                return
            if prev[0] - odom[0] <= self._tol:
                self.on_skip("order", f"out-of-order odometry: stamp {ns_to_s(odom[0]):.3f} s is older than "
                                      f"the previous one ({ns_to_s(prev[0]):.3f} s); skipped")
                return
            self.restart(f"odometry time went back from {ns_to_s(prev[0]):.3f} s to {ns_to_s(odom[0]):.3f} s "
                         "(a loop or a restart)")
            prev = None
        self._prev_odom = odom
        if prev is None:
            return
        scan = _latest_at(self._scans, prev[0])
        if scan is None:
            self.on_skip("noscan", f"no scan at or before t={ns_to_s(prev[0]):.3f} s yet; skipping")
            return
        self._give(prev[0], prev[1], scan[1], tuple(prev[2]), tuple(odom[2]))

    def _give(self, t: int, pose, ranges, prev: tuple, cmd: tuple) -> None:
        """Validation, the time rules, then ``on_observation``. An observation that cannot be
        scored is skipped before the time rules see it: its stamp restarts nothing."""
        if not self._looks_valid(pose, ranges, prev, cmd):
            try:
                Observation(t / NS_PER_S, pose, ranges, prev, cmd).validate(self.spec)
            except ValueError as e:
                self.on_skip("invalid", f"bad observation at t={ns_to_s(t):.3f} s skipped: {e}")
                return
        last = self._last_ns
        if last is not None and t <= last:
            if t == last:
                self.on_skip("duplicate", _text_duplicate(t))
                return
            if last - t <= self._tol:
                self.on_skip("order", _text_order(t, last))
                return
            self._restart_time(_text_back(last, t))
            if self.action_source == "cmd_vel":
                prev = (0.0, 0.0)
        self._last_ns = t
        self.on_observation(t, Observation(t / NS_PER_S, pose, ranges, prev, cmd))

    def _looks_valid(self, pose, ranges, prev, cmd) -> bool:
        """A fast sufficient test for :meth:`Observation.validate` (called when this fails,
        for its verdict and its message): NaN and inf survive a sum (an overflow only sends
        a good observation the slow way)."""
        try:
            return (len(pose) == 3 and len(prev) == 2 and len(cmd) == 2
                    and math.isfinite(pose[0] + pose[1] + pose[2] + prev[0] + prev[1] + cmd[0] + cmd[1])
                    and getattr(ranges, "ndim", 0) == 1 and len(ranges) == self._beams)
        except TypeError:
            return False


def _latest_at(history: deque, t: int) -> Optional[tuple]:
    """The entry with the latest stamp <= ``t`` (the newest first: the usual answer)."""
    best = None
    for item in reversed(history):
        s = item[0]
        if s <= t and (best is None or s > best[0]):
            best = item
            if s == t:
                break
    return best


# --------------------------------------------------------------------------------------------
# The same rules over a whole recording at once


@dataclass
class BulkObservations:
    """What a :class:`Bookkeeper` gives out over a recording, from :func:`bulk_observations`:
    per observation the position of its command among the events, its stamp, the rows of its
    odometry and scan, previous command and command, and how many restarts came before it
    (goal sets and time going back, its own included); ``skips`` (event position, kind, text)."""

    event: np.ndarray
    stamp: np.ndarray
    odom: np.ndarray
    scan: np.ndarray
    prev: np.ndarray
    cmd: np.ndarray
    restarts: np.ndarray
    skips: list


def _latest_row(is_kind: np.ndarray) -> np.ndarray:
    """Per event, the row (count - 1) of the latest event of a kind at or before it; -1: none."""
    return np.cumsum(is_kind) - 1


def bulk_observations(spec: StateSpec, reorder_tolerance_ns: int, is_odom: np.ndarray, is_scan: np.ndarray,
                      is_cmd: np.ndarray, restart: np.ndarray, odom_ns: np.ndarray, poses: np.ndarray,
                      scan_ns: np.ndarray, cmds: np.ndarray) -> Optional[BulkObservations]:
    """The observations a :class:`Bookkeeper` (``cmd_vel``, unstamped commands) gives out over
    a recording, without a Python step per message, where no command has to wait.

    Every command then pairs with the latest odometry and the latest scan received before it
    (their stamps equal: the usual step of a simulator), and only the time rules, the clamped
    previous command and the restarts remain; those are computed on whole arrays.

    Args:
        spec, reorder_tolerance_ns: as for :class:`Bookkeeper`.
        is_odom, is_scan, is_cmd, restart: (E,) per event in receive order, what it is (the
            odometry and scans that reach the bookkeeper; ``restart``: a goal set that changed).
        odom_ns, poses, scan_ns: stamps and poses of the odometry and scans given, in order.
        cmds: (K, 2) the commands, in order.
    Returns:
        None when some command would wait for its scan, or an observation is one that the
        bookkeeper's quick check sends to :meth:`Observation.validate` (bad input): then the
        recording must go through a :class:`Bookkeeper` message by message.
    """
    tol = int(reorder_tolerance_ns)
    pos = np.flatnonzero(is_cmd)
    cmds = np.asarray(cmds, np.float64).reshape(-1, 2)
    if not len(pos):
        none = np.zeros(0, np.int64)
        return BulkObservations(none, none, none, none, np.zeros((0, 2)), np.zeros((0, 2)), none, [])
    odom_row, scan_row = _latest_row(is_odom)[pos], _latest_row(is_scan)[pos]
    n_restarts = np.cumsum(restart)[pos]  # goal-set restarts before each command
    finite = np.isfinite(cmds).all(axis=1)
    skips = [(int(p), "cmd", _text_cmd(*cmds[k].tolist())) for k, p in zip(np.flatnonzero(~finite).tolist(),
                                                                               pos[~finite].tolist())]
    # the previous command: the clamp of the last finite command since the last goal-set restart
    clamped = np.stack([np.clip(cmds[:, 0], 0.0, float(spec.v_max)),
                        np.clip(cmds[:, 1], -float(spec.omega_max), float(spec.omega_max))], axis=1)
    last_finite = np.maximum.accumulate(np.where(finite, np.arange(len(cmds)), -1))
    before = np.concatenate([[-1], last_finite[:-1]])
    have = (before >= 0) & (n_restarts[np.maximum(before, 0)] == n_restarts)
    prev = np.where(have[:, None], clamped[np.maximum(before, 0)], 0.0)
    waiting = finite & (odom_row < 0)
    skips += [(int(p), "waiting", TEXT_WAITING) for p in pos[waiting].tolist()]
    give = finite & ~waiting
    k = np.flatnonzero(give)
    o, s = odom_row[k], scan_row[k]
    if np.any(s < 0) or np.any(scan_ns[np.maximum(s, 0)] != odom_ns[o]):
        return None  # a command that waits for its scan
    pose, pr, cm = poses[o], prev[k], cmds[k]
    total = pose[:, 0] + pose[:, 1] + pose[:, 2] + pr[:, 0] + pr[:, 1] + cm[:, 0] + cm[:, 1]
    if not np.all(np.isfinite(total)):
        return None
    keep, back = _time_rules(odom_ns[o], n_restarts[k], tol, pos[k], skips)
    k, o, s = k[keep], o[keep], s[keep]
    pr = prev[k].copy()
    pr[back[keep]] = 0.0  # time restarted: the previous command of that observation is (0, 0)
    skips.sort(key=lambda x: x[0])
    return BulkObservations(pos[k], odom_ns[o], o, s, pr, cmds[k], n_restarts[k] + np.cumsum(back)[keep], skips)


def _time_rules(t: np.ndarray, segment: np.ndarray, tol: int, pos: np.ndarray, skips: list):
    """The time rules of :meth:`Bookkeeper._give` over candidate stamps ``t`` in order (a new
    ``segment`` value: a goal-set restart, nothing given yet). Returns (kept, time restarted
    here); appends the skips. The stamp each is compared with is the running maximum of those
    given since the last restart (a skipped one is never newer), so only a restart needs a step."""
    n = len(t)
    keep, back = np.zeros(n, bool), np.zeros(n, bool)
    starts = np.flatnonzero(np.concatenate([[True], segment[1:] != segment[:-1]])) if n else np.zeros(0, int)
    for a, b in zip(starts.tolist(), starts[1:].tolist() + [n]):
        last = None
        width = 1024
        while a < b:
            w = t[a:min(b, a + width)]
            run = np.maximum.accumulate(w)
            ref = run if last is None else np.maximum(run, last)
            ref_before = np.concatenate([[last if last is not None else w[0] - 1], ref[:-1]])
            jump = np.flatnonzero(w < ref_before - tol)
            end = int(jump[0]) if len(jump) else len(w)
            if not len(jump) and a + len(w) < b:
                width *= 2
            seg, rb = w[:end], ref_before[:end]
            ok = seg > rb
            for j in np.flatnonzero(~ok).tolist():
                ti, li = int(seg[j]), int(rb[j])
                skips.append((int(pos[a + j]), "duplicate", _text_duplicate(ti)) if ti == li
                             else (int(pos[a + j]), "order", _text_order(ti, li)))
            keep[a:a + end] = ok
            if end:
                last = int(ref[end - 1])
            a += end
            if len(jump):
                keep[a] = back[a] = True  # time went back: a restart, and this one is taken
                last = int(t[a])
                a += 1
    return keep, back
