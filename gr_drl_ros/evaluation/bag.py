"""Offline goal recognition over a recorded bag: ``evaluate bag <path>`` (no ROS graph).

    evaluate bag BAG [--model PT] [--measure maxutil|advantage|likelihood] [--temperature T]
                     [--forgetting F] [--sigma S] [--critic-head min|q1] [--score-floor F]
                     [--observability P] [--mode sampling|failure] [--noise none|gaussian|...]
                     [--snr-db DB] [--seed N] [--out DIR] [--plot] [--json]

Runs the same recogniser core (:mod:`gr_drl_ros.core.recognizer`) and filters
(:mod:`gr_drl_ros.core.filters`) that ``recognizer_node`` runs, batched over the whole bag:

1. Decode ``odom``, ``scan`` and ``cmd_vel`` straight from their CDR bytes, vectorised with
   numpy (rosbags' deserialiser is the fallback for anything unusual, e.g. big-endian data).
2. Pair them as the live node does (:func:`pair_observations`): each ``cmd_vel`` is one
   observation with the latest ``odom`` and ``scan`` received before it, the previous
   ``cmd_vel`` (clamped to the model's limits) as ``prev_cmd``, and the odometry stamp as
   its time.
3. Follow the node's bookkeeping message by message (:func:`evaluate_data`): the goal set in
   force (the node's start goals, then ``candidate_goals``; a different set restarts), the
   time rules (older than the last update by at most ``reorder_tolerance_s``: skipped; by
   more: restart), validation, the online observation filter; ``prev_cmd`` is (0, 0) after
   every restart.
4. Score every observation against every goal in one batched pass
   (:func:`gr_drl_ros.core.recognizer.score_batch`) and turn running scores into posteriors
   (:func:`gr_drl_ros.core.recognizer.posteriors_from_scores`).

Prints the final answer against the bag's true goal (``true_goal`` / ``true_goal/name``) and,
when the bag holds the live node's ``goal_estimate``, how far the offline posteriors are from
the recorded ones. Writes ``posteriors.csv`` (and ``posteriors.png`` with ``--plot``) to
``--out``. No rclpy: this module and everything it imports run without ROS.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.bags import io as bag_io

log = logging.getLogger(__name__)

from gr_drl_ros.nodes.topics import (CANDIDATE_GOALS, CMD_VEL, GOAL_ESTIMATE, ODOM,  # noqa: E402
                               SCAN, TRUE_GOAL, TRUE_GOAL_NAME)

REQUIRED = (ODOM, SCAN, CMD_VEL)

_KIND_ODOM, _KIND_SCAN, _KIND_CMD = 0, 1, 2


# --------------------------------------------------------------------------------------------
# Vectorised CDR decoding (little-endian CDR as rclpy writes it; offsets are relative to the
# byte after the 4-byte encapsulation header, with natural alignment).


def _align(r: int, n: int) -> int:
    return (r + n - 1) // n * n


def _gather(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """(N, width) bytes at ``starts`` of a flat uint8 buffer."""
    return buf[starts[:, None] + np.arange(width)[None, :]]


def _is_le(d: bytes) -> bool:
    return len(d) >= 4 and d[1] == 0x01


def decode_twists(datas: Sequence[bytes]) -> np.ndarray:
    """geometry_msgs/Twist -> (N, 2) (linear.x, angular.z)."""
    out = np.empty((len(datas), 2))
    if not datas:
        return out
    fast = np.array([_is_le(d) and len(d) >= 52 for d in datas])
    if fast.any():
        idx = np.flatnonzero(fast)
        lens = np.array([len(datas[i]) for i in idx])
        buf = np.frombuffer(b"".join(datas[i] for i in idx), np.uint8)
        starts = np.concatenate([[0], np.cumsum(lens)[:-1]]) + 4
        vals = _gather(buf, starts, 48).copy().view("<f8")
        out[idx, 0], out[idx, 1] = vals[:, 0], vals[:, 5]
    for i in np.flatnonzero(~fast):
        m = bag_io.deserialize(datas[i], "geometry_msgs/msg/Twist")
        out[i] = (m.linear.x, m.angular.z)
    return out


def _join_with_stamps(datas: Sequence[bytes], idx) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Concatenate the messages ``idx`` into one byte buffer; returns (buffer, offset of each
    message, header stamp of each in seconds). Every message starts with a std_msgs/Header."""
    lens = np.array([len(datas[i]) for i in idx])
    buf = np.frombuffer(b"".join(datas[i] for i in idx), np.uint8)
    base = np.concatenate([[0], np.cumsum(lens)[:-1]])
    stamp = _gather(buf, base + 4, 8).copy()
    sec = stamp[:, :4].copy().view("<i4")[:, 0].astype(np.float64)
    nsec = stamp[:, 4:].copy().view("<u4")[:, 0].astype(np.float64)
    return buf, base, sec + nsec * 1e-9


def decode_odoms(datas: Sequence[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """nav_msgs/Odometry -> (stamps (N,) s, poses (N, 3) x, y, yaw)."""
    n = len(datas)
    t, poses = np.empty(n), np.empty((n, 3))
    if not n:
        return t, poses
    offs = np.full(n, -1)
    for i, d in enumerate(datas):
        if not _is_le(d):
            continue
        (l1,) = struct.unpack_from("<I", d, 12)
        r = _align(12 + l1, 4)
        (l2,) = struct.unpack_from("<I", d, 4 + r)
        r = _align(r + 4 + l2, 8)
        if 4 + r + 56 <= len(d):
            offs[i] = 4 + r
    fast = offs >= 0
    if fast.any():
        idx = np.flatnonzero(fast)
        buf, base, stamps = _join_with_stamps(datas, idx)
        p = _gather(buf, base + offs[idx], 56).copy().view("<f8")
        qx, qy, qz, qw = p[:, 3], p[:, 4], p[:, 5], p[:, 6]
        t[idx] = stamps
        poses[idx, 0], poses[idx, 1] = p[:, 0], p[:, 1]
        poses[idx, 2] = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    for i in np.flatnonzero(~fast):
        m = bag_io.deserialize(datas[i], "nav_msgs/msg/Odometry")
        q = m.pose.pose.orientation
        t[i] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        poses[i] = (m.pose.pose.position.x, m.pose.pose.position.y,
                    math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))
    return t, poses


def decode_scans(datas: Sequence[bytes]) -> tuple[np.ndarray, list[np.ndarray]]:
    """sensor_msgs/LaserScan -> (stamps (N,) s, ranges per scan, float64, readings outside
    [range_min, range_max] or non-finite as inf, as :func:`gr_drl_ros.nodes.conversions.scan_ranges`)."""
    n = len(datas)
    t = np.empty(n)
    ranges: list[Optional[np.ndarray]] = [None] * n
    if not n:
        return t, []
    groups: dict[tuple[int, int], list[int]] = {}
    for i, d in enumerate(datas):
        if not _is_le(d):
            continue
        (l1,) = struct.unpack_from("<I", d, 12)
        r = _align(12 + l1, 4)  # angle_min
        (count,) = struct.unpack_from("<I", d, 4 + r + 28)
        if 4 + r + 32 + 4 * count <= len(d):
            groups.setdefault((4 + r, count), []).append(i)
    for (off, count), idx in groups.items():
        buf, base, stamps = _join_with_stamps(datas, idx)
        hdr = _gather(buf, base + off, 28).copy().view("<f4").astype(np.float64)
        rmin, rmax = hdr[:, 5:6], hdr[:, 6:7]
        r = _gather(buf, base + off + 32, 4 * count).copy().view("<f4").astype(np.float64)
        r = np.where(~np.isfinite(r) | (r < rmin) | (r > rmax), np.inf, r)
        t[idx] = stamps
        for k, i in enumerate(idx):
            ranges[i] = r[k]
    for i in range(n):
        if ranges[i] is None:
            m = bag_io.deserialize(datas[i], "sensor_msgs/msg/LaserScan")
            r = np.asarray(m.ranges, dtype=np.float64)
            ranges[i] = np.where(~np.isfinite(r) | (r < m.range_min) | (r > m.range_max), np.inf, r)
            t[i] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
    return t, ranges  # type: ignore[return-value]


# --------------------------------------------------------------------------------------------
# Pairing and time rules (pure; the live node follows the same rules message by message)


def pair_observations(kinds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pair a receive-ordered stream of odom/scan/cmd events as ``recognizer_node`` does.

    Each command is paired with the latest odometry and the latest scan received before it
    (the state it was chosen in). A command with no odometry or no scan before it is no
    observation, but still becomes the ``prev_cmd`` of the next one.

    Args:
        kinds: (E,) event kinds in receive order: 0 odom, 1 scan, 2 cmd.
    Returns:
        (odom_index, scan_index) per command, in command order: indices into the odometry
        and scan sequences, -1 where there is none yet.
    """
    kinds = np.asarray(kinds)
    pos = np.arange(len(kinds))
    is_cmd = kinds == _KIND_CMD

    def latest(kind):
        is_k = kinds == kind
        seen = np.maximum.accumulate(np.where(is_k, pos, -1)) >= 0 if len(kinds) else np.zeros(0, bool)
        return np.where(seen, np.cumsum(is_k) - 1, -1)[is_cmd]

    return latest(_KIND_ODOM), latest(_KIND_SCAN)


# --------------------------------------------------------------------------------------------
# Reading a bag into arrays


@dataclass
class BagData:
    """What a bag holds for recognition, decoded, in receive order."""

    path: str
    cmds: np.ndarray  #: (K, 2) every finite cmd_vel (v, omega), in receive order
    cmd_recv: np.ndarray  #: (K,) their receive times, ns
    cmd_odom: np.ndarray  #: (K,) index of the latest odometry before each command (-1: none)
    cmd_scan: np.ndarray  #: (K,) index of the latest scan before each command (-1: none)
    odom_t: np.ndarray  #: (No,) odometry stamps, s
    odom_poses: np.ndarray  #: (No, 3)
    #: (Ns, beams) array of ranges when every scan has the same beam count, else a list of arrays
    scans: object
    goal_sets: list  #: (receive ns, (G, 2)) of every candidate_goals message
    true_goal: Optional[tuple]
    true_goal_name: str
    estimates: list = field(default_factory=list)  #: recorded goal_estimate messages, decoded
    problems: list = field(default_factory=list)

    @property
    def paired(self) -> np.ndarray:
        """(K,) commands that have an odometry and a scan before them (observations)."""
        return (self.cmd_odom >= 0) & (self.cmd_scan >= 0)


def _topic(bag: bag_io.Bag, name: str, ns: str) -> str:
    """The bag's full name for a relative topic (``odom`` -> ``/odom``, or ``/robot1/odom``
    when that is the only match)."""
    if ns:
        return f"{ns}/{name}"
    full = bag_io.normalize_topic(name)
    if full in bag.topics:
        return full
    cands = [t for t in bag.topics if t.endswith("/" + name)]
    return cands[0] if len(cands) == 1 else full


def read_bag_data(path: str | Path, namespace: str = "") -> BagData:
    """Decode a bag's odometry, scans, commands, goal sets, true goal and recorded estimates.

    Args:
        path: the bag.
        namespace: the robot namespace whose topics to use (``/robot1``); by default the
            plain names, or the only namespaced match.
    Raises:
        bag_io.BagError: unreadable bag, or no messages on odom/scan/cmd_vel
            (:class:`bag_io.MissingTopicsError` names them).
    """
    bag = bag_io.open_bag(path)
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    names = {rel: _topic(bag, rel, ns) for rel in
             (ODOM, SCAN, CMD_VEL, CANDIDATE_GOALS, TRUE_GOAL, TRUE_GOAL_NAME, GOAL_ESTIMATE)}
    bag.require([names[r] for r in REQUIRED])
    kind_of = {names[ODOM]: _KIND_ODOM, names[SCAN]: _KIND_SCAN, names[CMD_VEL]: _KIND_CMD}
    streams: dict[int, list] = {0: [], 1: [], 2: []}
    kinds, cmd_recv, goal_sets, est_msgs = [], [], [], []
    true_goal, true_name = None, ""
    for m in bag.messages():
        k = kind_of.get(m.topic)
        if k is not None:
            kinds.append(k)
            streams[k].append(m.data)
            if k == _KIND_CMD:
                cmd_recv.append(m.timestamp)
        elif m.topic == names[CANDIDATE_GOALS]:
            pa = bag_io.deserialize(m.data, m.msgtype)
            goal_sets.append((m.timestamp, np.array([[p.position.x, p.position.y] for p in pa.poses],
                                                    dtype=np.float64).reshape(-1, 2)))
        elif m.topic == names[TRUE_GOAL]:
            ps = bag_io.deserialize(m.data, m.msgtype)
            true_goal = (ps.pose.position.x, ps.pose.position.y)
        elif m.topic == names[TRUE_GOAL_NAME]:
            true_name = bag_io.deserialize(m.data, m.msgtype).data
        elif m.topic == names[GOAL_ESTIMATE]:
            est_msgs.append(m)
    problems = list(bag.problems)
    odom_t, odom_poses = decode_odoms(streams[_KIND_ODOM])
    _, scans = decode_scans(streams[_KIND_SCAN])
    if scans and len({len(r) for r in scans}) == 1:
        scans = np.stack(scans)  # one beam count (the usual bag): one array, indexed without a loop
    cmds = decode_twists(streams[_KIND_CMD])
    kinds = np.asarray(kinds, dtype=np.int8)
    # a non-finite command is dropped by the live node (it does not become prev_cmd either)
    finite = np.all(np.isfinite(cmds), axis=1)
    if not finite.all():
        problems.append(f"{names[CMD_VEL]}: {int((~finite).sum())} non-finite commands skipped")
        cmd_pos = np.flatnonzero(kinds == _KIND_CMD)
        keep = np.ones(len(kinds), bool)
        keep[cmd_pos[~finite]] = False
        kinds, cmds = kinds[keep], cmds[finite]
        cmd_recv = list(np.asarray(cmd_recv)[finite])
    cmd_odom, cmd_scan = pair_observations(kinds)
    return BagData(str(path), cmds.reshape(-1, 2), np.asarray(cmd_recv, dtype=np.int64),
                   cmd_odom, cmd_scan, odom_t, odom_poses, scans,
                   goal_sets, true_goal, true_name, decode_estimates(est_msgs), problems)


def decode_estimates(msgs: list) -> list[dict]:
    """Recorded ``goal_estimate`` messages (sensor_msgs/JointState: ``name`` = goal ids,
    ``position`` = posterior, ``header.stamp`` = observation time) -> dicts with ``t``,
    ``recv_ns``, ``ids``, ``p``. Messages of another type are skipped with a warning."""
    out = []
    for m in msgs:
        if m.msgtype != "sensor_msgs/msg/JointState":
            log.warning("goal_estimate of type %s is not understood; skipped", m.msgtype)
            continue
        js = bag_io.deserialize(m.data, m.msgtype)
        out.append({"t": js.header.stamp.sec + js.header.stamp.nanosec * 1e-9, "recv_ns": m.timestamp,
                    "ids": list(js.name), "p": np.asarray(js.position, dtype=np.float64)})
    return out


# --------------------------------------------------------------------------------------------
# Recognition over the bag


@dataclass
class BagEvaluation:
    """Offline posteriors of a bag, one row per observation offered to the recogniser.

    Attributes:
        t: (T,) observation times (s).
        segment: (T,) run id (a new run after a time jump back or a new goal set).
        delivered: (T,) whether the filters delivered it (an update of the posterior).
        goal_ids: per row, the ids of the goals its posterior is over.
        posteriors: per row, the posterior (G,) after that observation.
        true_goal_id: the true goal matched to the final goal set (None if unknown).
        final_id: the final answer (argmax of the last posterior).
        recorded_max_abs_diff: max |offline - recorded| over the recorded goal_estimate
            messages matched by time (None when the bag has none).
        n_matched: how many recorded estimates were compared.
        scores: per row, the running scores (G,) the posterior is the softmax of (over the
            temperature); :mod:`gr_drl_ros.evaluation.calibrate` refits the temperature on them.
    """

    t: np.ndarray
    segment: np.ndarray
    delivered: np.ndarray
    goal_ids: list
    posteriors: list
    true_goal_id: Optional[str]
    final_id: Optional[str]
    recorded_max_abs_diff: Optional[float] = None
    n_matched: int = 0
    problems: list = field(default_factory=list)
    scores: list = field(default_factory=list)

    @property
    def correct(self) -> Optional[bool]:
        return None if self.true_goal_id is None or self.final_id is None else self.final_id == self.true_goal_id


def _goal_ids(goals: np.ndarray, known: Optional[np.ndarray], known_ids: Optional[Sequence[str]]) -> list:
    """Ids as ``recognizer_node`` gives topic goals: the id of the known (parameter/world) goal
    within 1 mm, else ``P<i>``; all ``P<i>`` if that would duplicate an id."""
    ids = []
    for i, (x, y) in enumerate(goals):
        if known is not None and len(known):
            d = np.hypot(known[:, 0] - x, known[:, 1] - y)
            if d.min() < 1e-3:
                ids.append(known_ids[int(np.argmin(d))])
                continue
        ids.append(f"P{i + 1}")
    return ids if len(set(ids)) == len(ids) else [f"P{i + 1}" for i in range(len(goals))]


def evaluate_data(data: BagData, policy, rcfg, fcfg=None, world_goals: Optional[np.ndarray] = None,
                  world_ids: Optional[Sequence[str]] = None) -> BagEvaluation:
    """Run the recogniser core over decoded bag data exactly as ``recognizer_node`` would have.

    The bookkeeping follows the node message by message (goal sets, time rules, validation,
    the online filter, ``prev_cmd`` clamped to the model's limits and zeroed on every
    restart); the scoring is one batched pass per goal set and the posteriors a cumulative
    sum per run.

    Args:
        data: from :func:`read_bag_data`.
        policy: :func:`gr_drl_ros.core.td3.load_policy` result.
        rcfg: :class:`gr_drl_ros.core.recognizer.RecognizerConfig`.
        fcfg: :class:`gr_drl_ros.core.filters.FilterConfig` (None: everything delivered, no noise).
        world_goals, world_ids: the goals the node starts with (its ``goals``/``goal_ids``
            parameters; ids of topic goals are matched to them). Used until the bag's first
            ``candidate_goals`` message.
    Raises:
        ValueError: no goal set at all, a bad goal set, or no observation.
    """
    from gr_drl_ros.core import filters
    from gr_drl_ros.core import recognizer

    spec = policy.spec
    problems = list(data.problems)
    known = None if world_goals is None else np.asarray(world_goals, dtype=np.float64).reshape(-1, 2)
    sets: list[tuple[np.ndarray, list]] = []
    if known is not None:
        sets.append(recognizer.check_goals(known, world_ids))
    for _, g in data.goal_sets:
        sets.append(recognizer.check_goals(g, _goal_ids(g, known, world_ids)))
    recv = np.array([r for r, _ in data.goal_sets], dtype=np.int64)
    # index into ``sets`` of the goal set in force at each command (-1: none yet)
    epoch = np.searchsorted(recv, data.cmd_recv, side="right") - 1 + (1 if known is not None else 0)
    if known is None:
        epoch = np.where(epoch < 0, -1, epoch)
    if not sets:
        raise ValueError(f"bag '{data.path}': no {CANDIDATE_GOALS} message and no goals given (--world)")
    filt = filters.ObservationFilter(fcfg) if fcfg is not None and not fcfg.passthrough else None
    K = len(data.cmds)
    # per-command facts, vectorised; the loop below only does the node's bookkeeping
    o_idx, s_idx = data.cmd_odom, data.cmd_scan
    paired = (o_idx >= 0) & (s_idx >= 0)
    t_cmd = np.where(o_idx >= 0, data.odom_t[np.maximum(o_idx, 0)] if len(data.odom_t) else np.nan, np.nan)
    pose_ok = np.all(np.isfinite(data.odom_poses[np.maximum(o_idx, 0)]), axis=1) if len(data.odom_t) else np.zeros(K, bool)
    if isinstance(data.scans, np.ndarray):
        beams = np.where(s_idx >= 0, data.scans.shape[1], -1)
    else:
        beams = np.array([len(data.scans[j]) if j >= 0 else -1 for j in s_idx.tolist()])
    valid = pose_ok & np.isfinite(t_cmd) & (beams == spec.beams)
    clamped = np.stack([np.clip(data.cmds[:, 0], 0.0, spec.v_max),
                        np.clip(data.cmds[:, 1], -spec.omega_max, spec.omega_max)], 1) if K else np.zeros((0, 2))
    rows_k, rows_prev, rows_run, rows_set, rows_del, noisy = [], [], [], [], [], []
    cur_set, cur_goals, run, last_t, prev = -1, None, -1, None, -1  # prev: index of the prev_cmd (-1: zero)
    n_skipped = {"order": 0, "invalid": 0, "nogoals": 0}
    tol = rcfg.reorder_tolerance_s
    fast = None if filt is not None else _bookkeeping_in_order(epoch, paired, t_cmd, valid, sets)
    if fast is not None:  # the same rows the loop below would give, found without it
        rows_k, rows_prev, rows_run, rows_set, n_skipped = fast
        rows_del = np.ones(len(rows_k), bool)
    loop_k = K if fast is None else 0  # the message-by-message loop, when the rows are not known yet
    for k, e, ok_pair, t, ok in zip(range(loop_k), epoch.tolist(), paired.tolist(), t_cmd.tolist(),
                                    valid.tolist()):
        if e != cur_set and e >= 0:
            g, ids = sets[e]
            same = cur_goals is not None and np.array_equal(g, cur_goals[0]) and ids == cur_goals[1]
            cur_set = e
            if not same:  # a new goal set: the node restarts (scores, filter, prev_cmd)
                cur_goals, run, last_t, prev = (g, ids), run + 1, None, -1
                if filt is not None:
                    filt.reset()
        obs_prev, prev = prev, k  # the node's ``finally``: this command is the next prev_cmd
        if not ok_pair or cur_goals is None:
            n_skipped["nogoals"] += ok_pair and cur_goals is None
            continue
        if last_t is not None and t < last_t:
            if last_t - t <= tol:
                n_skipped["order"] += 1
                continue
            run, last_t, obs_prev = run + 1, None, -1  # time went back: restart
            if filt is not None:
                filt.reset()
        if not ok:
            n_skipped["invalid"] += 1
            continue
        delivered = True
        if filt is not None:
            pc = tuple(clamped[obs_prev]) if obs_prev >= 0 else (0.0, 0.0)
            seen = filt.apply(recognizer.Observation(t, tuple(data.odom_poses[o_idx[k]]), data.scans[s_idx[k]], pc,
                                                     (float(data.cmds[k, 0]), float(data.cmds[k, 1]))))
            delivered = seen is not None
            noisy.append(seen)
        if delivered:
            last_t = t
        rows_k.append(k)
        rows_prev.append(obs_prev)
        rows_run.append(run)
        rows_set.append(cur_set)
        rows_del.append(delivered)
    for key, what in (("order", "out-of-order observations skipped"),
                      ("invalid", "observations failed validation (non-finite pose, beam count)"),
                      ("nogoals", "observations before any goal set skipped")):
        if n_skipped[key]:
            problems.append(f"{n_skipped[key]} {what}")
    T = len(rows_k)
    if T == 0:
        raise ValueError(f"bag '{data.path}': no observation could be made (each needs a {CMD_VEL} "
                         f"after an {ODOM} and a {SCAN}, and a goal set)")
    kk, pk = np.array(rows_k), np.array(rows_prev)
    run_arr, set_arr, del_arr = np.array(rows_run), np.array(rows_set), np.array(rows_del, bool)
    t_arr = t_cmd[kk]
    poses = data.odom_poses[o_idx[kk]]
    if isinstance(data.scans, np.ndarray):
        ranges = data.scans[s_idx[kk]]
    else:
        ranges = np.stack([data.scans[j] for j in s_idx[kk].tolist()])
    prevs = np.where((pk >= 0)[:, None], clamped[np.maximum(pk, 0)], 0.0)
    cmds = data.cmds[kk]
    if filt is not None:  # the noisy values the filter delivered (undelivered rows score nothing)
        for r, seen in enumerate(noisy):
            if seen is not None:
                poses[r], ranges[r], prevs[r], cmds[r] = seen.pose, seen.ranges, seen.prev_cmd, seen.cmd
    step = np.zeros((T, 0))
    posts: list = [None] * T
    running_rows: list = [None] * T
    ids_rows: list = [None] * T
    for e in np.unique(set_arr):
        rows = np.flatnonzero(set_arr == e)
        goals, ids = sets[int(e)]
        step = recognizer.score_batch(policy, ranges[rows], poses[rows], prevs[rows], cmds[rows], goals,
                                      rcfg.measure, rcfg.sigma, rcfg.critic_head, rcfg.denoise)
        for r_id in np.unique(run_arr[rows]):
            sel = run_arr[rows] == r_id
            rr = rows[sel]
            running, post = recognizer.posteriors_from_scores(step[sel], rcfg, delivered=del_arr[rr])
            if rr[-1] - rr[0] + 1 == len(rr):  # contiguous rows (the usual case): slice assignment
                posts[rr[0]:rr[-1] + 1] = list(post)
                running_rows[rr[0]:rr[-1] + 1] = list(running)
                ids_rows[rr[0]:rr[-1] + 1] = [ids] * len(rr)
                continue
            for j, row in enumerate(rr):
                posts[row], running_rows[row], ids_rows[row] = post[j], running[j], ids
    final_ids = ids_rows[-1]
    final_id = final_ids[int(np.argmax(posts[-1]))]
    true_id = match_true_goal(data, sets[int(set_arr[-1])][0], final_ids)
    ev = BagEvaluation(t_arr, run_arr, del_arr, ids_rows, posts, true_id, final_id, problems=problems,
                       scores=running_rows)
    compare_recorded(ev, data)
    return ev


def _bookkeeping_in_order(epoch: np.ndarray, paired: np.ndarray, t_cmd: np.ndarray, valid: np.ndarray,
                          sets: list) -> Optional[tuple]:
    """The node's bookkeeping without a per-message loop, for the usual bag: no filter and
    observation times that never go back within a goal set (then no observation is skipped
    as out of order and time never restarts). Returns None when that does not hold (the
    caller then runs the general loop), else the arrays (command index, index of its
    prev_cmd or -1, run, goal set) of the observations and the loop's skip counts."""
    K = len(epoch)
    run_of = np.full(K, -1)
    starts = []
    change = np.flatnonzero(np.diff(epoch, prepend=-2) != 0)
    cur, run = None, -1
    for i, c in enumerate(change.tolist()):
        e = int(epoch[c])
        if e < 0:
            continue
        g, ids = sets[e]
        if cur is None or not (np.array_equal(g, cur[0]) and ids == cur[1]):
            cur, run = (g, ids), run + 1
            starts.append(c)
        run_of[c:change[i + 1] if i + 1 < len(change) else K] = run
    cand = np.flatnonzero(paired & (epoch >= 0) & np.isfinite(t_cmd))
    same_run = run_of[cand[1:]] == run_of[cand[:-1]]
    if np.any(same_run & (t_cmd[cand[1:]] < t_cmd[cand[:-1]])):
        return None
    prev = np.arange(K) - 1
    prev[np.asarray(starts, dtype=np.int64)] = -1  # a new goal set zeroes prev_cmd
    has = epoch >= 0
    kk = np.flatnonzero(paired & has & valid)
    skipped = {"order": 0, "invalid": int(np.sum(paired & has & ~valid)), "nogoals": int(np.sum(paired & ~has))}
    return kk, prev[kk], run_of[kk], epoch[kk], skipped


def match_true_goal(data: BagData, goals: np.ndarray, ids: list, tol: float = 0.05) -> Optional[str]:
    """The id of the true goal among ``goals``: the goal within ``tol`` metres of the
    ``true_goal`` position, else its name (``true_goal/name``) if that is one of ``ids``."""
    if data.true_goal is not None:
        d = np.hypot(goals[:, 0] - data.true_goal[0], goals[:, 1] - data.true_goal[1])
        if d.min() <= tol:
            return ids[int(np.argmin(d))]
    if data.true_goal_name in ids:
        return data.true_goal_name
    return None


def compare_recorded(ev: BagEvaluation, data: BagData, time_tol: float = 1e-6) -> None:
    """Fill ``recorded_max_abs_diff``: each recorded estimate against the offline posterior of
    the delivered observation with the same time and goal ids (rows are searched in order,
    so a looping bag matches each pass)."""
    if not data.estimates or not len(ev.t):
        return
    rows = np.flatnonzero(ev.delivered)
    worst, n, j = 0.0, 0, 0
    for est in data.estimates:
        k = j
        while k < len(rows) and abs(ev.t[rows[k]] - est["t"]) > time_tol:
            k += 1
        if k == len(rows):
            continue
        row = rows[k]
        j = k + 1
        p = ev.posteriors[row]
        if list(est["ids"]) != list(ev.goal_ids[row]) or len(p) != len(est["p"]):
            continue
        worst = max(worst, float(np.max(np.abs(est["p"] - p))))
        n += 1
    ev.recorded_max_abs_diff, ev.n_matched = (worst if n else None), n


# --------------------------------------------------------------------------------------------
# Output


def write_csv(ev: BagEvaluation, path: Path) -> None:
    """``t, segment, delivered, best, p_<id>...`` one row per observation."""
    width = max(len(i) for i in ev.goal_ids)
    ids0 = max(ev.goal_ids, key=len)
    with open(path, "w", encoding="utf8") as f:
        f.write(",".join(["t", "segment", "delivered", "best", *[f"p_{g}" for g in ids0]]) + "\n")
        for k in range(len(ev.t)):
            p, ids = ev.posteriors[k], ev.goal_ids[k]
            cells = [f"{ev.t[k]:.9f}", str(int(ev.segment[k])), str(int(ev.delivered[k])), ids[int(np.argmax(p))]]
            cells += [f"{x:.9g}" for x in p] + [""] * (width - len(p))
            f.write(",".join(cells) + "\n")


def write_plot(ev: BagEvaluation, path: Path, title: str) -> None:
    """Posterior of each goal over time (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    ids = max(ev.goal_ids, key=len)
    P = np.full((len(ev.t), len(ids)), np.nan)
    for k, p in enumerate(ev.posteriors):
        P[k, :len(p)] = p
    t = ev.t - ev.t[0]
    for g in range(len(ids)):
        lw = 2.5 if ids[g] == ev.true_goal_id else 1.2
        ax.plot(t, P[:, g], lw=lw, label=ids[g] + (" (true)" if ids[g] == ev.true_goal_id else ""))
    ax.set_xlabel("time since first observation (s)")
    ax.set_ylabel("P(goal | observations)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.legend(loc="center left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def node_goals(world: Optional[str], data: BagData) -> tuple[Optional[np.ndarray], Optional[list]]:
    """The goal set ``recognizer_node`` starts with, as far as the bag tells.

    The node's default is every goal of the test map (``goals``/``goal_ids`` parameters); a
    demo run passes a subset by id. With a recorded ``goal_estimate`` the ids it names are
    taken (in its order) from the world (``world``, default ``test_map``); otherwise all of
    the world's goals. Goals from ``candidate_goals`` messages in the bag take over from them
    as they arrive, with ids matched to these.
    """
    from sim_bridge.world_config import load_world

    w = load_world(world or "test_map")
    by_id = {g.name: (g.x, g.y) for g in w.goals}
    if data.estimates and all(i in by_id for i in data.estimates[0]["ids"]):
        ids = list(data.estimates[0]["ids"])
    else:
        ids = [g.name for g in w.goals]
    return np.array([by_id[i] for i in ids], dtype=np.float64), ids


def build_parser() -> argparse.ArgumentParser:
    from gr_drl_ros.core import filters
    from gr_drl_ros.core import recognizer
    from gr_drl_ros.core import scan_denoise

    ap = argparse.ArgumentParser(prog="evaluate bag", description="Offline goal recognition over a bag.")
    ap.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    ap.add_argument("--model", default=None, help="TD3 checkpoint (default: the shipped model)")
    d = recognizer.RecognizerConfig()  # the recogniser's (and recognizer_node's) defaults
    ap.add_argument("--measure", default=d.measure, choices=recognizer.MEASURES)
    ap.add_argument("--temperature", type=float, default=d.temperature)
    ap.add_argument("--forgetting", type=float, default=d.forgetting)
    ap.add_argument("--sigma", type=float, default=d.sigma)
    ap.add_argument("--critic-head", default=d.critic_head, choices=recognizer.CRITIC_HEADS)
    ap.add_argument("--scan-denoise", default=d.scan_denoise, choices=scan_denoise.MODES,
                    help="laser median before pooling (auto: only scans estimated noisier than the threshold)")
    ap.add_argument("--scan-median-window", type=int, default=d.scan_median_window)
    ap.add_argument("--scan-noise-threshold", type=float, default=d.scan_noise_threshold,
                    help="metres of estimated per-beam noise above which auto denoises")
    ap.add_argument("--score-floor", type=float, default=d.score_floor,
                    help="soft floor -F on each observation's score (0 = off)")
    ap.add_argument("--reorder-tolerance", type=float, default=d.reorder_tolerance_s,
                    help="seconds an older observation is skipped rather than restarting")
    ap.add_argument("--observability", type=float, default=1.0, help="fraction of observations delivered")
    ap.add_argument("--mode", default="sampling", choices=filters.MODES)
    ap.add_argument("--noise", default="none", choices=filters.NOISES)
    ap.add_argument("--snr-db", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--namespace", default="", help="robot namespace of the topics (/robot1)")
    ap.add_argument("--world", default=None,
                    help="world whose goals the recogniser started with (default: test_map, as the node)")
    ap.add_argument("--out", default=None, help="directory for posteriors.csv (and .png with --plot)")
    ap.add_argument("--plot", action="store_true", help="also write posteriors.png")
    ap.add_argument("--json", action="store_true", help="print one JSON line with the result")
    return ap


def main(argv: Optional[list[str]] = None) -> int:
    """``evaluate bag ...``: returns 0 on success, 2 on a bad bag / bad arguments."""
    from gr_drl_ros.core import filters
    from gr_drl_ros import paths
    from gr_drl_ros.core import recognizer
    from gr_drl_ros.core.td3 import ModelLoadError, load_policy

    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        rcfg = recognizer.RecognizerConfig(measure=args.measure, temperature=args.temperature,
                                           forgetting=args.forgetting, sigma=args.sigma, critic_head=args.critic_head,
                                           reorder_tolerance_s=args.reorder_tolerance,
                                           scan_denoise=args.scan_denoise, scan_median_window=args.scan_median_window,
                                           scan_noise_threshold=args.scan_noise_threshold,
                                           score_floor=args.score_floor)
        fcfg = filters.FilterConfig(observability=args.observability, mode=args.mode, noise=args.noise,
                                    snr_db=args.snr_db, seed=args.seed)
        data = read_bag_data(args.bag, args.namespace)
        world_goals, world_ids = node_goals(args.world, data)
        policy = load_policy(args.model or paths.default_model())
        ev = evaluate_data(data, policy, rcfg, None if fcfg.passthrough else fcfg, world_goals, world_ids)
        for p in ev.problems:
            print(f"evaluate bag: warning: {p}", file=sys.stderr)
    except (bag_io.BagError, ValueError, ModelLoadError, FileNotFoundError) as e:
        print(f"evaluate bag: {e}", file=sys.stderr)
        return 2
    name = Path(args.bag).name
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(ev, out / "posteriors.csv")
        if args.plot:
            write_plot(ev, out / "posteriors.png", f"{name}: {args.measure}")
    p_final = ev.posteriors[-1]
    res = {"bag": str(args.bag), "observations": int(len(ev.t)), "delivered": int(ev.delivered.sum()),
           "measure": args.measure, "final": ev.final_id, "p_final": float(np.max(p_final)),
           "true_goal": ev.true_goal_id, "correct": ev.correct,
           "recorded_max_abs_diff": ev.recorded_max_abs_diff, "recorded_matched": ev.n_matched}
    if args.json:
        print(json.dumps(res))
    else:
        ids = ev.goal_ids[-1]
        print(f"bag {name}: {len(ev.t)} observations ({int(ev.delivered.sum())} delivered), "
              f"{ev.t[-1] - ev.t[0]:.1f} s, measure {args.measure}")
        print("final posterior: " + "  ".join(f"{g}={p:.3f}" for g, p in zip(ids, p_final)))
        verdict = "unknown true goal" if ev.correct is None else ("correct" if ev.correct else "WRONG")
        print(f"final answer: {ev.final_id}; true goal: {ev.true_goal_id or '?'} -> {verdict}")
        if ev.recorded_max_abs_diff is not None:
            print(f"vs the live node's goal_estimate: {ev.n_matched} matched, "
                  f"max |offline - live| = {ev.recorded_max_abs_diff:.2e}")
            if ev.recorded_max_abs_diff > 1e-3:
                print("  (large: the live node probably ran other settings or another model; give them with "
                      "--model/--measure/--critic-head/--temperature/... to reproduce it)")
        if args.out:
            print(f"wrote {Path(args.out) / 'posteriors.csv'}" + (" and posteriors.png" if args.plot else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
