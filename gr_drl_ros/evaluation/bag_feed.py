"""A decoded bag through the node's bookkeeping (:class:`gr_drl_ros.core.bookkeeping.Bookkeeper`):
:func:`feed` gives the observations ``recognizer_node`` would have scored, in its order, as
arrays (:class:`Fed`), with the skips it would have logged.

Two ways, one set of rules: a bag whose every command pairs at once with the latest odometry
and scan (a simulator's step: equal stamps, unstamped ``Twist``), read without the online
filter, goes through :func:`gr_drl_ros.core.bookkeeping.bulk_observations` on whole arrays;
any other bag message by message through a :class:`Bookkeeper` (:func:`run_bookkeeping`).
``test_bulk_feed_equals_bookkeeper`` holds the two equal. No rclpy.
"""

from __future__ import annotations

import contextlib
import gc
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.core.bookkeeping import NS_PER_S, Bookkeeper, bulk_observations
from gr_drl_ros.core.rows import rows_of
from gr_drl_ros.evaluation.bag_data import KIND_CMD, KIND_GOALS, KIND_ODOM, KIND_SCAN, BagData
from gr_drl_ros.nodes.topics import CANDIDATE_GOALS, ODOM, SCAN


@dataclass
class Fed:
    """The observations given out over a bag, in the order the node would score them."""

    stamps: np.ndarray  #: (T,) integer ns
    poses: np.ndarray  #: (T, 3)
    ranges: np.ndarray  #: (T, beams)
    prevs: np.ndarray  #: (T, 2)
    cmds: np.ndarray  #: (T, 2)
    runs: np.ndarray  #: (T,) run id: a new run at every restart (a new goal set, time going back)
    sets: np.ndarray  #: (T,) index of the goal set in force
    delivered: np.ndarray  #: (T,) whether the online filter delivered it
    skipped: dict  #: kind -> [count, first text], in the order the kinds first occurred


def _text_field(kind: int, stamp_ns: int) -> str:
    if kind == KIND_ODOM:
        return f"{ODOM} at t={stamp_ns / NS_PER_S:.3f} s has a non-finite pose field; skipped"
    return f"{SCAN} at t={stamp_ns / NS_PER_S:.3f} s has a non-finite range_min or range_max; skipped"


def _text_nogoals(stamp_ns: int) -> str:
    return f"observation at t={stamp_ns / NS_PER_S:.3f} s before any goal set; skipped"


class _Run:
    """What the bookkeeper gives out over a bag, collected in the order the node would score it."""

    def __init__(self, filt):
        self.filt = filt
        self.run = -1  # a new run at every restart (a new goal set, time going back)
        self.cur_set = -1  # index of the goal set in force (-1: none yet)
        self.stamps, self.poses, self.ranges, self.prevs, self.cmds = [], [], [], [], []
        self.runs, self.sets, self.delivered = [], [], []
        self.skipped: dict[str, list] = {}
        self.scan_row_of: Optional[dict] = None  # id of a scan row view -> its row (see run_bookkeeping)

    def observe(self, stamp: int, obs) -> None:
        if self.cur_set < 0:
            self.skip("nogoals", _text_nogoals(stamp))
            return
        seen = obs if self.filt is None else self.filt.apply(obs)
        delivered = seen is not None
        seen = obs if seen is None else seen  # undelivered rows score nothing; their values do not matter
        self.stamps.append(stamp)
        self.poses.append(seen.pose)
        self.ranges.append(seen.ranges)
        self.prevs.append(seen.prev_cmd)
        self.cmds.append(seen.cmd)
        self.runs.append(self.run)
        self.sets.append(self.cur_set)
        self.delivered.append(delivered)

    def skip(self, kind: str, text: str) -> None:
        seen = self.skipped.setdefault(kind, [0, text])
        seen[0] += 1

    def restart(self, _reason: str) -> None:
        self.run += 1
        if self.filt is not None:
            self.filt.reset()

    def arrays(self, scans) -> Fed:
        """What was collected as arrays; the scans gathered from the bag's scan array by row
        when every row is known (no filter), else stacked."""
        rows = None if self.scan_row_of is None else [self.scan_row_of.get(id(r), -1) for r in self.ranges]
        if rows is not None and rows and min(rows) >= 0:
            ranges = scans[np.asarray(rows)]
        elif self.ranges:
            ranges = np.stack(self.ranges).astype(np.float64, copy=False)
        else:
            ranges = np.zeros((0, 0))
        f64 = (lambda x, w: np.asarray(x, dtype=np.float64).reshape(-1, w))
        return Fed(np.asarray(self.stamps, dtype=np.int64), f64(self.poses, 3), ranges, f64(self.prevs, 2),
                   f64(self.cmds, 2), np.asarray(self.runs, dtype=np.int64), np.asarray(self.sets, dtype=np.int64),
                   np.asarray(self.delivered, dtype=bool), self.skipped)


@contextlib.contextmanager
def no_gc_pauses():
    """The cyclic garbage collector off for a while: the bookkeeping loop makes millions of
    small objects that are not cycles, and the collector re-scanning them halved its speed
    (``benchmark offline``, docs/bags.md)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _goal_installer(book: Bookkeeper, out: _Run, sets: list):
    """``install(goals, ids=None, topic=True) -> bool``: a goal set checked, then handed to the
    bookkeeper; True when it changed the set in force (``sets`` and ``out.cur_set`` follow)."""
    from gr_drl_ros.core.recognizer import check_goals

    def install(goals, ids=None, topic=True) -> bool:
        try:
            g, checked = check_goals(goals, ids)
        except ValueError as e:
            out.skip("goals", f"{CANDIDATE_GOALS}: a goal set refused ({e}); the old set kept")
            return False
        change = book.goal_set(g, None if topic else checked)
        if change is None:
            return False
        sets.append(change)
        out.cur_set = len(sets) - 1
        return True

    return install


def _start(data: BagData, spec, rcfg, out: _Run, world_goals, world_ids):
    book = Bookkeeper(spec, int(round(rcfg.reorder_tolerance_s * NS_PER_S)), "cmd_vel",
                      on_observation=out.observe, on_skip=out.skip, on_restart=out.restart)
    sets: list[tuple[np.ndarray, list]] = []
    install = _goal_installer(book, out, sets)
    if world_goals is not None:
        known = np.asarray(world_goals, dtype=np.float64).reshape(-1, 2)
        book.set_known_goals(known, world_ids)
        install(known, world_ids, topic=False)
    return book, sets, install


def run_bookkeeping(data: BagData, spec, rcfg, fcfg=None, world_goals: Optional[np.ndarray] = None,
                    world_ids: Optional[Sequence[str]] = None) -> tuple[_Run, list]:
    """Feed the bag's messages in receive order through the node's
    :class:`gr_drl_ros.core.bookkeeping.Bookkeeper` (and the online filter); returns what it
    gave out and the goal sets installed, (goals, ids) in order."""
    from gr_drl_ros.core import filters

    filt = filters.ObservationFilter(fcfg) if fcfg is not None and not fcfg.passthrough else None
    out = _Run(filt)
    book, sets, install = _start(data, spec, rcfg, out, world_goals, world_ids)
    poses = data.odom_poses.tolist()
    odom_ns, scan_ns = data.odom_ns.tolist(), data.scan_ns.tolist()
    cmds = data.cmds.tolist()
    cmd_ns = None if data.cmd_ns is None else data.cmd_ns.tolist()
    scans = data.scans
    odom_ok = [True] * len(odom_ns) if data.odom_ok is None else data.odom_ok.tolist()
    scan_ok = [True] * len(scan_ns) if data.scan_ok is None else data.scan_ok.tolist()
    odometry, scan, command = book.odometry, book.scan, book.command
    # one scan array and no filter: remember which row each scan the bookkeeper holds is, so
    # that the observations' scans are gathered with one index instead of stacking 1e5 arrays
    row_of = out.scan_row_of = {} if isinstance(scans, np.ndarray) and filt is None else None
    for kind, i in zip(data.kinds.tolist(), data.index.tolist()):
        if kind == KIND_ODOM:
            if odom_ok[i]:
                odometry(odom_ns[i], poses[i])
            else:
                out.skip("field", _text_field(KIND_ODOM, odom_ns[i]))
        elif kind == KIND_SCAN:
            if scan_ok[i]:
                r = scans[i]
                if row_of is not None:
                    row_of[id(r)] = i
                scan(scan_ns[i], r)
            else:
                out.skip("field", _text_field(KIND_SCAN, scan_ns[i]))
        elif kind == KIND_CMD:
            v, w = cmds[i]
            command(v, w, None if cmd_ns is None else cmd_ns[i])
        else:
            install(data.goal_sets[i][1])
    book.flush()
    if not sets:
        raise ValueError(f"bag '{data.path}': no {CANDIDATE_GOALS} message and no goals given (--world)")
    return out, sets


def _bulk(data: BagData, spec, rcfg, world_goals, world_ids) -> Optional[tuple[Fed, list]]:
    """:func:`run_bookkeeping` without the filter, on whole arrays; None where the bag needs
    the message-by-message path (see the module docstring)."""
    scans = data.scans
    if data.cmd_ns is not None or not isinstance(scans, np.ndarray) or scans.ndim != 2 \
            or scans.shape[1] != int(spec.beams):
        return None
    out = _Run(None)
    book, sets, install = _start(data, spec, rcfg, out, world_goals, world_ids)
    base = len(sets)  # restarts and goal sets before the first message (the start goals)
    kinds, index = data.kinds, data.index
    odom_ok = np.ones(len(data.odom_ns), bool) if data.odom_ok is None else data.odom_ok
    scan_ok = np.ones(len(data.scan_ns), bool) if data.scan_ok is None else data.scan_ok
    is_odom, is_scan = kinds == KIND_ODOM, kinds == KIND_SCAN
    skips = []  # (event position, kind, text)
    for k, ok, stamps in ((KIND_ODOM, odom_ok, data.odom_ns), (KIND_SCAN, scan_ok, data.scan_ns)):
        bad = np.flatnonzero((kinds == k) & ~ok[np.where(kinds == k, index, 0)])
        skips += [(p, "field", _text_field(k, int(stamps[index[p]]))) for p in bad.tolist()]
    fed_odom, fed_scan = is_odom & odom_ok[np.where(is_odom, index, 0)], is_scan & scan_ok[np.where(is_scan, index, 0)]
    restart = np.zeros(len(kinds), bool)
    here = [0]
    out.skip = lambda kind, text: skips.append((here[0], kind, text))  # a refused set, where it came
    for p in np.flatnonzero(kinds == KIND_GOALS).tolist():
        here[0] = p
        restart[p] = install(data.goal_sets[index[p]][1])
    del out.skip
    if not sets:
        raise ValueError(f"bag '{data.path}': no {CANDIDATE_GOALS} message and no goals given (--world)")
    got = bulk_observations(spec, book.reorder_tolerance_ns, fed_odom, fed_scan, kinds == KIND_CMD, restart,
                            data.odom_ns[odom_ok],
                            data.odom_poses[odom_ok], data.scan_ns[scan_ok], data.cmds)
    if got is None:
        return None
    odom_rows, scan_rows = np.flatnonzero(odom_ok)[got.odom], np.flatnonzero(scan_ok)[got.scan]
    set_of = base + np.cumsum(restart)[got.event] - 1
    early = set_of < 0
    skips += [(int(p), "nogoals", _text_nogoals(int(t))) for p, t in zip(got.event[early], got.stamp[early])]
    skips += got.skips
    skips.sort(key=lambda x: x[0])
    for _, kind, text in skips:
        out.skip(kind, text)
    keep = ~early
    n = int(keep.sum())
    return Fed(got.stamp[keep], data.odom_poses[odom_rows[keep]], rows_of(scans, scan_rows[keep]), got.prev[keep],
               got.cmd[keep], (base + got.restarts - 1)[keep], set_of[keep], np.ones(n, bool), out.skipped), sets



def feed(data: BagData, spec, rcfg, fcfg=None, world_goals: Optional[np.ndarray] = None,
         world_ids: Optional[Sequence[str]] = None, bulk: bool = True) -> tuple[Fed, list]:
    """The observations the node would have scored over ``data`` and the goal sets installed,
    (goals, ids) in order; ``bulk=False`` forces the message-by-message path.

    Raises:
        ValueError: no goal set at all.
    """
    if bulk and (fcfg is None or fcfg.passthrough):
        got = _bulk(data, spec, rcfg, world_goals, world_ids)
        if got is not None:
            return got
    out, sets = run_bookkeeping(data, spec, rcfg, fcfg, world_goals, world_ids)
    return out.arrays(data.scans), sets
