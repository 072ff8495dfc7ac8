"""Offline goal recognition over a recorded bag: ``evaluate bag <path>`` (no ROS graph).

    evaluate bag BAG [--model PT] [--measure maxutil|advantage|likelihood] [--temperature T]
                     [--forgetting F] [--sigma S] [--critic-head min|q1]
                     [--observability P] [--mode sampling|failure] [--noise none|gaussian|...]
                     [--snr-db DB] [--seed N] [--out DIR] [--plot] [--json]

Runs the same recogniser core (:mod:`gr_drl_ros.recognizer`) and filters
(:mod:`gr_drl_ros.filters`) that ``recognizer_node`` runs, batched over the whole bag:

1. Decode ``odom``, ``scan`` and ``cmd_vel`` straight from their CDR bytes, vectorised with
   numpy (rosbags' deserialiser is the fallback for anything unusual, e.g. big-endian data).
2. Pair them as the live node does (:func:`pair_observations`): each ``cmd_vel`` is one
   observation with the latest ``odom`` and ``scan`` received before it, the previous
   ``cmd_vel`` as ``prev_cmd`` ((0, 0) for the first), and the odometry stamp as its time.
3. Apply the recogniser's time rules (:func:`time_segments`: an observation older than the
   last by at most ``reorder_tolerance_s`` is skipped, older by more restarts the scores) and
   the goal set in force (``candidate_goals``; a new set restarts the scores).
4. Score every observation against every goal in one batched pass
   (:func:`gr_drl_ros.recognizer.score_batch`) and turn running scores into posteriors
   (:func:`gr_drl_ros.recognizer.posteriors_from_scores`).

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

from gr_drl_ros import bag_io

log = logging.getLogger(__name__)

# Topic names as in gr_drl_ros.qos (which imports rclpy, so it cannot be imported here);
# test_bag_eval checks that they agree.
ODOM, SCAN, CMD_VEL = "odom", "scan", "cmd_vel"
CANDIDATE_GOALS, TRUE_GOAL, TRUE_GOAL_NAME = "candidate_goals", "true_goal", "true_goal/name"
GOAL_ESTIMATE = "goal_estimate"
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
        lens = np.array([len(datas[i]) for i in idx])
        buf = np.frombuffer(b"".join(datas[i] for i in idx), np.uint8)
        base = np.concatenate([[0], np.cumsum(lens)[:-1]])
        stamp = _gather(buf, base + 4, 8).copy()
        sec = stamp[:, :4].copy().view("<i4")[:, 0].astype(np.float64)
        nsec = stamp[:, 4:].copy().view("<u4")[:, 0].astype(np.float64)
        p = _gather(buf, base + offs[idx], 56).copy().view("<f8")
        qx, qy, qz, qw = p[:, 3], p[:, 4], p[:, 5], p[:, 6]
        t[idx] = sec + nsec * 1e-9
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
    [range_min, range_max] or non-finite as inf, as :func:`gr_drl_ros.conversions.scan_ranges`)."""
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
        lens = np.array([len(datas[i]) for i in idx])
        buf = np.frombuffer(b"".join(datas[i] for i in idx), np.uint8)
        base = np.concatenate([[0], np.cumsum(lens)[:-1]])
        stamp = _gather(buf, base + 4, 8).copy()
        sec = stamp[:, :4].copy().view("<i4")[:, 0].astype(np.float64)
        nsec = stamp[:, 4:].copy().view("<u4")[:, 0].astype(np.float64)
        hdr = _gather(buf, base + off, 28).copy().view("<f4").astype(np.float64)
        rmin, rmax = hdr[:, 5:6], hdr[:, 6:7]
        r = _gather(buf, base + off + 32, 4 * count).copy().view("<f4").astype(np.float64)
        r = np.where(~np.isfinite(r) | (r < rmin) | (r > rmax), np.inf, r)
        t[idx] = sec + nsec * 1e-9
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


def pair_observations(kinds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pair a receive-ordered stream of odom/scan/cmd events into observations.

    Each command is one observation with the latest odometry and scan received before it;
    commands before the first odometry or scan are not observations (nothing to pair them
    with) but still become the ``prev_cmd`` of the next one.

    Args:
        kinds: (E,) event kinds in receive order: 0 odom, 1 scan, 2 cmd.
    Returns:
        (cmd_index, odom_index, scan_index, prev_cmd_index) for every observation: indices
        into the per-kind sequences (the k-th cmd, the j-th odom, ...); ``prev_cmd_index`` is
        -1 for the first command of the stream (then prev_cmd = (0, 0)).
    """
    kinds = np.asarray(kinds)
    pos = np.arange(len(kinds))

    def latest(kind):
        is_k = kinds == kind
        seq = np.cumsum(is_k) - 1  # index of the latest event of this kind at each position
        return np.where(np.maximum.accumulate(np.where(is_k, pos, -1)) >= 0, seq, -1)

    lo, ls = latest(_KIND_ODOM), latest(_KIND_SCAN)
    is_cmd = kinds == _KIND_CMD
    cmd_idx = np.cumsum(is_cmd)[is_cmd] - 1
    o, s = lo[is_cmd], ls[is_cmd]
    ok = (o >= 0) & (s >= 0)
    return cmd_idx[ok], o[ok], s[ok], cmd_idx[ok] - 1


def time_segments(t: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """The recogniser's time rules over a whole stream.

    An observation older than the last one taken by at most ``tolerance`` seconds is skipped;
    older by more restarts the recogniser (a looping bag, a reset simulator).

    Returns:
        (taken (T,) bool, segment id (T,) int: observations with the same id share one run).
    """
    taken = np.zeros(len(t), bool)
    seg = np.zeros(len(t), int)
    last, sid = None, 0
    for i, ti in enumerate(np.asarray(t, dtype=np.float64)):
        if last is not None and ti < last:
            if last - ti <= tolerance:
                seg[i] = sid
                continue
            sid += 1
        taken[i], seg[i], last = True, sid, ti
    return taken, seg


# --------------------------------------------------------------------------------------------
# Reading a bag into arrays


@dataclass
class BagData:
    """What a bag holds for recognition, decoded."""

    path: str
    t: np.ndarray  #: (T,) observation times (odometry stamps), s
    recv_ns: np.ndarray  #: (T,) receive time of each observation's command, ns
    poses: np.ndarray  #: (T, 3)
    ranges: np.ndarray  #: (T, beams)
    prev_cmds: np.ndarray  #: (T, 2)
    cmds: np.ndarray  #: (T, 2)
    goal_sets: list[tuple[int, np.ndarray]]  #: (receive ns, (G, 2)) of every candidate_goals message
    true_goal: Optional[tuple[float, float]]
    true_goal_name: str
    estimates: list[dict] = field(default_factory=list)  #: recorded goal_estimate messages, decoded
    problems: list[str] = field(default_factory=list)


def _topic(bag: bag_io.Bag, name: str) -> Optional[str]:
    """The bag's full name for a relative topic (``odom`` -> ``/odom`` or ``/robot1/odom``)."""
    full = bag_io.normalize_topic(name)
    if full in bag.topics:
        return full
    cands = [t for t in bag.topics if t.endswith("/" + name.lstrip("/"))]
    return cands[0] if len(cands) == 1 else None


def read_bag_data(path: str | Path, namespace: str = "") -> BagData:
    """Decode and pair a bag's odometry, scans and commands (see the module docstring).

    Args:
        path: the bag.
        namespace: the robot namespace whose topics to use (``/robot1``); by default the
            plain names, or the only namespaced match.
    Raises:
        bag_io.BagError: unreadable bag, or no messages on odom/scan/cmd_vel
            (:class:`bag_io.MissingTopicsError`).
    """
    bag = bag_io.open_bag(path)
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    names = {rel: (f"{ns}/{rel}" if ns else _topic(bag, rel)) for rel in
             (ODOM, SCAN, CMD_VEL, CANDIDATE_GOALS, TRUE_GOAL, TRUE_GOAL_NAME, GOAL_ESTIMATE)}
    bag.require([names[r] or bag_io.normalize_topic(f"{ns}/{r}" if ns else r) for r in REQUIRED])
    kind_of = {names[ODOM]: _KIND_ODOM, names[SCAN]: _KIND_SCAN, names[CMD_VEL]: _KIND_CMD}
    streams: dict[int, list[bytes]] = {0: [], 1: [], 2: []}
    kinds, cmd_recv = [], []
    goal_sets, est_msgs = [], []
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
            goal_sets.append((m.timestamp, np.array([[p.position.x, p.position.y] for p in pa.poses]).reshape(-1, 2)))
        elif m.topic == names[TRUE_GOAL]:
            ps = bag_io.deserialize(m.data, m.msgtype)
            true_goal = (ps.pose.position.x, ps.pose.position.y)
        elif m.topic == names[TRUE_GOAL_NAME]:
            true_name = bag_io.deserialize(m.data, m.msgtype).data
        elif m.topic == names[GOAL_ESTIMATE]:
            est_msgs.append(m)
    odom_t, odom_poses = decode_odoms(streams[_KIND_ODOM])
    _, scan_ranges = decode_scans(streams[_KIND_SCAN])
    cmds_all = decode_twists(streams[_KIND_CMD])
    ci, oi, si, pi = pair_observations(np.asarray(kinds, dtype=np.int8))
    beams = {len(scan_ranges[j]) for j in si} if len(si) else {0}
    problems = list(bag.problems)
    if len(beams) > 1:
        common = max(beams, key=lambda b: sum(1 for j in si if len(scan_ranges[j]) == b))
        keep = np.array([len(scan_ranges[j]) == common for j in si])
        problems.append(f"{names[SCAN]}: scans with {sorted(beams)} beams; kept the {common}-beam ones")
        ci, oi, si, pi = ci[keep], oi[keep], si[keep], pi[keep]
    zero = np.zeros((1, 2))
    prev = np.where((pi >= 0)[:, None], cmds_all[np.maximum(pi, 0)], zero)
    est = decode_estimates(est_msgs)
    return BagData(str(path), odom_t[oi], np.asarray(cmd_recv, dtype=np.int64)[ci], odom_poses[oi],
                   np.stack([scan_ranges[j] for j in si]) if len(si) else np.zeros((0, 0)),
                   prev, cmds_all[ci], goal_sets, true_goal, true_name, est, problems)


def decode_estimates(msgs: list) -> list[dict]:
    """Recorded ``goal_estimate`` messages -> ``{"t", "recv_ns", "ids", "p"}`` dicts.

    Understands the recogniser node's message (see ``recognizer_node``'s docstring); any
    message that does not decode is skipped with a warning.
    """
    out = []
    for m in msgs:
        try:
            out.append(_decode_estimate(bag_io.deserialize(m.data, m.msgtype), m.msgtype, m.timestamp))
        except Exception as e:  # a foreign or damaged estimate must not stop the evaluation
            log.warning("goal_estimate at %d ns: cannot decode %s (%s)", m.timestamp, m.msgtype, e)
    return out


def _decode_estimate(msg, msgtype: str, recv_ns: int) -> dict:
    raise ValueError(f"unsupported goal_estimate type {msgtype}")


# --------------------------------------------------------------------------------------------
# Recognition over the bag


@dataclass
class BagEvaluation:
    """Offline posteriors of a bag.

    Attributes:
        t: (T,) observation times (s).
        segment: (T,) run id (a new run after a time jump back or a new goal set).
        delivered: (T,) whether the observation reached the recogniser (filters, time rules).
        goal_ids: per row, the ids of the goals its posterior is over.
        posteriors: per row, the posterior (G,) after that observation.
        true_goal_id: the true goal matched to the final goal set (None if unknown).
        final_id: the final answer (argmax of the last posterior).
        recorded_max_abs_diff: max |offline - recorded| over the recorded goal_estimate
            messages matched by time (None when the bag has none).
        n_matched: how many recorded estimates were compared.
    """

    t: np.ndarray
    segment: np.ndarray
    delivered: np.ndarray
    goal_ids: list[list[str]]
    posteriors: list[np.ndarray]
    true_goal_id: Optional[str]
    final_id: Optional[str]
    recorded_max_abs_diff: Optional[float] = None
    n_matched: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def correct(self) -> Optional[bool]:
        return None if self.true_goal_id is None or self.final_id is None else self.final_id == self.true_goal_id


def goals_in_force(data: BagData, fallback: Optional[np.ndarray] = None) -> np.ndarray:
    """(T,) index into ``data.goal_sets`` of the set in force at each observation (-1: none,
    or ``len(goal_sets)`` for ``fallback`` when given and the bag has no earlier set)."""
    recv = np.array([g[0] for g in data.goal_sets], dtype=np.int64)
    idx = np.searchsorted(recv, data.recv_ns, side="right") - 1 if len(recv) else np.full(len(data.t), -1)
    if fallback is not None:
        idx = np.where(idx < 0, len(data.goal_sets), idx)
    return idx


def evaluate_data(data: BagData, policy, rcfg, fcfg=None, fallback_goals: Optional[np.ndarray] = None,
                  goal_ids: Optional[Sequence[str]] = None) -> BagEvaluation:
    """Run the recogniser core over decoded bag data (see the module docstring).

    Args:
        data: from :func:`read_bag_data`.
        policy: :func:`gr_drl_ros.td3.load_policy` result.
        rcfg: :class:`gr_drl_ros.recognizer.RecognizerConfig`.
        fcfg: :class:`gr_drl_ros.filters.FilterConfig` (None: everything delivered, no noise).
        fallback_goals: (G, 2) goals for observations before any ``candidate_goals`` message.
        goal_ids: ids for the goals (default ``G1..GG``, as the recogniser names them).
    Raises:
        ValueError: no goal set for any observation, or a bad goal set.
    """
    from gr_drl_ros import filters, recognizer

    sets = [g for _, g in data.goal_sets] + ([np.asarray(fallback_goals, float)] if fallback_goals is not None else [])
    epoch = goals_in_force(data, fallback_goals)
    problems = list(data.problems)
    T = len(data.t)
    if T == 0:
        raise ValueError(f"bag '{data.path}': no observation (no {CMD_VEL} message after an {ODOM} and a {SCAN})")
    if np.all(epoch < 0):
        raise ValueError(f"bag '{data.path}': no {CANDIDATE_GOALS} message before any observation; "
                         "give the goals with --world or --goals")
    if np.any(epoch < 0):
        problems.append(f"{int(np.sum(epoch < 0))} observations before the first {CANDIDATE_GOALS} were not scored")
    checked = {}
    for e in set(int(x) for x in epoch if x >= 0):
        checked[e] = recognizer.check_goals(sets[e], None if goal_ids is None or len(goal_ids) != len(sets[e]) else goal_ids)
    taken, tseg = time_segments(data.t, rcfg.reorder_tolerance_s)
    if fcfg is not None:
        mask, noisy = filters.filter_arrays(data.poses, data.ranges, data.prev_cmds, data.cmds, fcfg)
    else:
        mask = np.ones(T, bool)
        noisy = {"poses": data.poses, "ranges": data.ranges, "prev_cmds": data.prev_cmds, "cmds": data.cmds}
    scored = epoch >= 0
    # a run restarts at a time jump back and at every new goal set (the recogniser resets)
    run_key = np.stack([tseg, epoch], 1)
    new_run = np.ones(T, bool)
    new_run[1:] = np.any(run_key[1:] != run_key[:-1], axis=1)
    segment = np.cumsum(new_run) - 1
    posts: list[Optional[np.ndarray]] = [None] * T
    ids_rows: list[list[str]] = [[] for _ in range(T)]
    for e, (goals, ids) in checked.items():
        rows = np.flatnonzero(epoch == e)
        sc = recognizer.score_batch(policy, noisy["ranges"][rows], noisy["poses"][rows], noisy["prev_cmds"][rows],
                                    noisy["cmds"][rows], goals, rcfg.measure, rcfg.sigma, rcfg.critic_head)
        for sid in np.unique(segment[rows]):
            sel = segment[rows] == sid
            r = rows[sel]
            _, post = recognizer.posteriors_from_scores(sc[sel], rcfg, delivered=(mask & taken)[r])
            for k, row in enumerate(r):
                posts[row] = post[k]
                ids_rows[row] = ids
    delivered = mask & taken & scored
    keep = np.flatnonzero(scored)
    final = keep[-1]
    final_ids = ids_rows[final]
    final_id = final_ids[int(np.argmax(posts[final]))]
    true_id = match_true_goal(data, checked[int(epoch[final])][0], final_ids)
    ev = BagEvaluation(data.t[keep], segment[keep], delivered[keep], [ids_rows[i] for i in keep],
                       [posts[i] for i in keep], true_id, final_id, problems=problems)
    compare_recorded(ev, data)
    return ev


def match_true_goal(data: BagData, goals: np.ndarray, ids: list[str], tol: float = 0.05) -> Optional[str]:
    """The id of the true goal among ``goals``: by name if it is one of ``ids``, else the goal
    within ``tol`` metres of the ``true_goal`` position."""
    if data.true_goal_name and data.true_goal_name in ids and data.true_goal is None:
        return data.true_goal_name
    if data.true_goal is not None:
        d = np.hypot(goals[:, 0] - data.true_goal[0], goals[:, 1] - data.true_goal[1])
        if d.min() <= tol:
            return ids[int(np.argmin(d))]
    if data.true_goal_name in ids:
        return data.true_goal_name
    return None


def compare_recorded(ev: BagEvaluation, data: BagData, time_tol: float = 1e-6) -> None:
    """Fill ``recorded_max_abs_diff``: each recorded estimate against the offline posterior of
    the observation with the same time (the last such row)."""
    if not data.estimates or not len(ev.t):
        return
    order = np.argsort(ev.t, kind="stable")
    ts = ev.t[order]
    worst, n = 0.0, 0
    for est in data.estimates:
        j = np.searchsorted(ts, est["t"] + time_tol, side="right") - 1
        if j < 0 or abs(ts[j] - est["t"]) > time_tol:
            continue
        row = order[j]
        p = ev.posteriors[row]
        if len(p) != len(est["p"]):
            continue
        if est.get("ids") and list(est["ids"]) != list(ev.goal_ids[row]):
            continue
        worst = max(worst, float(np.max(np.abs(np.asarray(est["p"]) - p))))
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


def build_parser() -> argparse.ArgumentParser:
    from gr_drl_ros import filters, recognizer

    ap = argparse.ArgumentParser(prog="evaluate bag", description="Offline goal recognition over a bag.")
    ap.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    ap.add_argument("--model", default=None, help="TD3 checkpoint (default: the shipped model)")
    ap.add_argument("--measure", default="maxutil", choices=recognizer.MEASURES)
    ap.add_argument("--temperature", type=float, default=recognizer.RecognizerConfig.temperature)
    ap.add_argument("--forgetting", type=float, default=recognizer.RecognizerConfig.forgetting)
    ap.add_argument("--sigma", type=float, default=recognizer.RecognizerConfig.sigma)
    ap.add_argument("--critic-head", default="min", choices=recognizer.CRITIC_HEADS)
    ap.add_argument("--observability", type=float, default=1.0, help="fraction of observations delivered")
    ap.add_argument("--mode", default="sampling", choices=filters.MODES)
    ap.add_argument("--noise", default="none", choices=filters.NOISES)
    ap.add_argument("--snr-db", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--namespace", default="", help="robot namespace of the topics (/robot1)")
    ap.add_argument("--world", default=None, help="take the goals from this world when the bag has none")
    ap.add_argument("--out", default=None, help="directory for posteriors.csv (and .png with --plot)")
    ap.add_argument("--plot", action="store_true", help="also write posteriors.png")
    ap.add_argument("--json", action="store_true", help="print one JSON line with the result")
    return ap


def main(argv: Optional[list[str]] = None) -> int:
    """``evaluate bag ...``: returns 0 on success, 2 on a bad bag / bad arguments."""
    from gr_drl_ros import filters, paths, recognizer
    from gr_drl_ros.td3 import ModelLoadError, load_policy

    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        rcfg = recognizer.RecognizerConfig(measure=args.measure, temperature=args.temperature,
                                           forgetting=args.forgetting, sigma=args.sigma, critic_head=args.critic_head)
        fcfg = filters.FilterConfig(observability=args.observability, mode=args.mode, noise=args.noise,
                                    snr_db=args.snr_db, seed=args.seed)
        data = read_bag_data(args.bag, args.namespace)
        for p in data.problems:
            print(f"evaluate bag: warning: {p}", file=sys.stderr)
        fallback, ids = None, None
        if args.world:
            from sim_bridge.world_config import load_world

            w = load_world(args.world)
            fallback = np.array([[g.x, g.y] for g in w.goals])
            ids = [g.name for g in w.goals]
        policy = load_policy(args.model or paths.default_model())
        ev = evaluate_data(data, policy, rcfg, None if fcfg.passthrough else fcfg, fallback, ids)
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
        if args.out:
            print(f"wrote {Path(args.out) / 'posteriors.csv'}" + (" and posteriors.png" if args.plot else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
