"""Decoding of the recorded message types from their CDR bytes into plain arrays, fast.

``odom``, ``scan``, ``cmd_vel`` (``Twist`` or ``TwistStamped``) and ``goal_estimate``
(``JointState``) as rclpy serialises them: little-endian CDR, offsets relative to the byte after
the 4-byte encapsulation header, natural alignment. The fixed-layout messages are decoded for a
whole bag at once with numpy (one concatenated buffer, string lengths read vectorised); anything
unusual (big-endian data, short or odd messages) goes through rosbags' deserialiser, so the
result is the same either way (``test_vectorised_decoders_equal_rclpy``). Stamps are integer
nanoseconds. No rclpy, no message types.
"""

from __future__ import annotations

import math
import struct
from typing import Sequence

import numpy as np

from gr_drl_ros.bags import io as bag_io
from gr_drl_ros.bags.table import PAD, Spans, value_at

NS_PER_S = 1_000_000_000


def _align(r, n: int):
    return (r + n - 1) // n * n


def _u32(buf: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return value_at(buf, starts, "<u4").astype(np.int64)


def _f8s(buf: np.ndarray, starts: np.ndarray, fields: Sequence[int]) -> np.ndarray:
    """(N, len(fields)) float64 at byte offsets ``starts + 8 * field``."""
    return _rows_at(buf, starts, "<f8", max(fields) + 1)[:, list(fields)]


def _rows_at(buf: np.ndarray, starts: np.ndarray, dtype: str, count: int, block: int = 2048):
    """(N, count) values of a little-endian ``dtype`` from byte offsets ``starts`` of a uint8
    buffer, gathered from the view of the buffer each offset's alignment allows (one index
    per value, not one per byte as :func:`gather`), in blocks of rows that stay in the cache."""
    dt = np.dtype(dtype)
    out = np.empty((len(starts), count), dt)
    cols = np.arange(count)
    size = dt.itemsize
    mod = starts % size
    for a in range(size):
        rows = np.flatnonzero(mod == a)
        if not len(rows):
            continue
        view = buf[a:a + (len(buf) - a) // size * size].view(dt)
        first = (starts[rows] - a) // size
        for k in range(0, len(rows), block):
            out[rows[k:k + block]] = view[first[k:k + block, None] + cols]
    return out


class _Joined:
    """The little-endian messages of at least ``min_len`` bytes in one buffer; ``rows`` are
    their indices in the input, ``base`` their offsets, ``size`` their lengths. ``datas``: CDR
    bytes, or :class:`gr_drl_ros.bags.table.Spans` (read in place; its buffer holds
    :data:`PAD` bytes after the last message)."""

    def __init__(self, datas, min_len: int):
        if isinstance(datas, Spans):
            size, start, buf = datas.size, datas.start, datas.buf
            ok = size >= min_len
            ok[ok] = buf[start[ok] + 1] == 0x01
            self.rows = np.flatnonzero(ok)
            self.buf, self.base, self.size = buf, start[ok], size[ok]
            return
        ok = [i for i, d in enumerate(datas) if len(d) >= min_len and d[1] == 0x01]
        self.rows = np.asarray(ok, dtype=np.int64)
        self.size = np.array([len(datas[i]) for i in ok], dtype=np.int64)
        joined = b"".join(datas[i] for i in ok)
        self.buf = np.frombuffer(joined + bytes(PAD), np.uint8)
        self.base = np.concatenate([[0], np.cumsum(self.size)[:-1]]).astype(np.int64) if ok else np.zeros(0, np.int64)

    def stamps(self) -> np.ndarray:
        """Header stamps (every message here starts with a std_msgs/Header), integer ns."""
        return _stamps_at(self, np.arange(len(self.rows)))

    def after_string(self, rel: np.ndarray, align: int) -> np.ndarray:
        """Relative offset after the string whose length sits at relative ``rel``, aligned."""
        return _align(rel + 4 + _u32(self.buf, self.base + 4 + rel), align)


def _stamp_of(m) -> int:
    return int(m.header.stamp.sec) * NS_PER_S + int(m.header.stamp.nanosec)


def decode_twists(datas: Sequence[bytes] | Spans) -> np.ndarray:
    """geometry_msgs/Twist -> (N, 2) (linear.x, angular.z)."""
    out = np.empty((len(datas), 2))
    j = _Joined(datas, 52)
    if len(j.rows):
        vals = _f8s(j.buf, j.base + 4, (0, 5))  # linear.x, angular.z
        out[j.rows, 0], out[j.rows, 1] = vals[:, 0], vals[:, 1]
    fast = np.zeros(len(datas), bool)
    fast[j.rows] = True
    for i in np.flatnonzero(~fast).tolist():
        m = bag_io.deserialize(datas[i], "geometry_msgs/msg/Twist")
        out[i] = (m.linear.x, m.angular.z)
    return out


def decode_twist_stampeds(datas: Sequence[bytes] | Spans) -> tuple[np.ndarray, np.ndarray]:
    """geometry_msgs/TwistStamped -> (stamps (N,) integer ns, (N, 2) (linear.x, angular.z))."""
    n = len(datas)
    t, out = np.empty(n, dtype=np.int64), np.empty((n, 2))
    j = _Joined(datas, 16)
    fast = np.zeros(n, bool)
    if len(j.rows):
        r = j.after_string(np.full(len(j.rows), 8), 8)  # header.frame_id, then the twist
        ok = 4 + r + 48 <= j.size
        rows = j.rows[ok]
        vals = _f8s(j.buf, (j.base + 4 + r)[ok], (0, 5))
        t[rows] = j.stamps()[ok]
        out[rows, 0], out[rows, 1] = vals[:, 0], vals[:, 1]
        fast[rows] = True
    for i in np.flatnonzero(~fast):
        m = bag_io.deserialize(datas[i], "geometry_msgs/msg/TwistStamped")
        t[i], out[i] = _stamp_of(m), (m.twist.linear.x, m.twist.angular.z)
    return t, out


#: the fields of nav_msgs/Odometry and sensor_msgs/LaserScan that must be finite (checked on the
#: message, before conversion: an infinite quaternion component can still give a finite yaw)
ODOM_FINITE_FIELDS = ("pose.pose.position.x", "pose.pose.position.y", "pose.pose.position.z",
                      "pose.pose.orientation.x", "pose.pose.orientation.y", "pose.pose.orientation.z",
                      "pose.pose.orientation.w")
SCAN_FINITE_FIELDS = ("range_min", "range_max")


def decode_odoms(datas: Sequence[bytes] | Spans, with_ok: bool = False):
    """nav_msgs/Odometry -> (stamps (N,) integer ns, poses (N, 3) x, y, yaw), and with
    ``with_ok`` (N,) whether every field of :data:`ODOM_FINITE_FIELDS` is finite."""
    n = len(datas)
    t, poses = np.empty(n, dtype=np.int64), np.empty((n, 3))
    ok_fields = np.ones(n, bool)
    j = _Joined(datas, 20)
    fast = np.zeros(n, bool)
    if len(j.rows):
        r = j.after_string(np.full(len(j.rows), 8), 4)  # header.frame_id
        ok = 4 + r + 4 <= j.size
        r = np.where(ok, r, 0)
        r = j.after_string(r, 8)  # child_frame_id, then pose.pose (position, orientation)
        ok &= 4 + r + 56 <= j.size
        rows = j.rows[ok]
        p = _f8s(j.buf, (j.base + 4 + r)[ok], range(7))
        qx, qy, qz, qw = p[:, 3], p[:, 4], p[:, 5], p[:, 6]
        t[rows] = j.stamps()[ok]
        poses[rows, 0], poses[rows, 1] = p[:, 0], p[:, 1]
        poses[rows, 2] = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        ok_fields[rows] = np.all(np.isfinite(p), axis=1)
        fast[rows] = True
    for i in np.flatnonzero(~fast):
        m = bag_io.deserialize(datas[i], "nav_msgs/msg/Odometry")
        q = m.pose.pose.orientation
        t[i] = _stamp_of(m)
        poses[i] = (m.pose.pose.position.x, m.pose.pose.position.y,
                    math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))
        pp = m.pose.pose.position
        ok_fields[i] = all(math.isfinite(v) for v in (pp.x, pp.y, pp.z, q.x, q.y, q.z, q.w))
    return (t, poses, ok_fields) if with_ok else (t, poses)


def _no_return(r: np.ndarray, rmin, rmax) -> np.ndarray:
    """Readings outside [range_min, range_max] or non-finite as inf, as
    :func:`gr_drl_ros.nodes.conversions.scan_ranges` (REP 117)."""
    return np.where(~np.isfinite(r) | (r < rmin) | (r > rmax), np.inf, r)


def _scan_rows(buf: np.ndarray, starts: np.ndarray, count: int, rmin: np.ndarray, rmax: np.ndarray) -> np.ndarray:
    """(N, count) ranges as float32 (the messages' own type: no value changes, and half the
    memory of float64, which the scoring converts to block by block) from the little-endian
    float32 readings at byte offsets ``starts`` of a uint8 buffer, readings outside [rmin,
    rmax] of their row (float32) or non-finite as inf (:func:`_no_return`), block by block,
    so that a block stays in the cache.

    Each row's bytes are one slice copy (a per-row copy is 2x faster than a gather with one
    index per reading at 360 beams, ``benchmark offline``). A reading is kept where
    ``fmax(rmin, -FLT_MAX) <= r <= fmin(rmax, FLT_MAX)``: the same test as "finite and not
    below rmin and not above rmax" for every r, rmin and rmax, NaN and infinities included
    (a NaN bound rejects nothing, as a comparison with NaN is false), in two comparisons."""
    out = np.empty((len(starts), count), np.float32)
    block = 1024
    nb = 4 * count
    tmp = np.empty((block, count), np.float32)
    raw = tmp.view(np.uint8).reshape(block, nb)
    keep, above = np.empty((block, count), bool), np.empty((block, count), bool)
    big = np.finfo(np.float32).max
    lo_all, hi_all = np.fmax(rmin, -big), np.fmin(rmax, big)
    for k in range(0, len(starts), block):
        rows = starts[k:k + block].tolist()
        n = len(rows)
        for i, s in enumerate(rows):
            raw[i] = buf[s:s + nb]
        r, ok, bad = tmp[:n], keep[:n], above[:n]
        np.greater_equal(r, lo_all[k:k + n, None], out=ok)
        np.less_equal(r, hi_all[k:k + n, None], out=bad)
        ok &= bad
        np.logical_not(ok, out=bad)
        o = out[k:k + n]
        np.copyto(o, r)
        np.copyto(o, np.inf, where=bad)
    return out


def decode_scans(datas, with_ok: bool = False):
    """sensor_msgs/LaserScan -> (stamps (N,) integer ns, ranges as float32, readings outside
    [range_min, range_max] or non-finite as inf), and with ``with_ok`` (N,) whether
    ``range_min`` and ``range_max`` are finite. The ranges are one (N, beams) array when every
    scan has the same beam count, else a list of (beams,) arrays. ``datas`` as for
    :class:`_Joined`."""
    n = len(datas)
    t = np.empty(n, dtype=np.int64)
    ok_fields = np.ones(n, bool)
    ranges: list = [None] * n
    j = _Joined(datas, 20)
    fast = np.zeros(n, bool)
    counts = np.zeros(0, np.int64)
    if len(j.rows):
        off = j.after_string(np.full(len(j.rows), 8), 4)  # angle_min
        ok = 4 + off + 32 <= j.size
        off = np.where(ok, off, 0)
        count = _u32(j.buf, j.base + 4 + off + 28)
        ok &= 4 + off + 32 + 4 * count <= j.size
        base = (j.base + 4 + off)[ok]
        rows = j.rows[ok]
        rmin, rmax = value_at(j.buf, base + 20, "<f4"), value_at(j.buf, base + 24, "<f4")  # range_min, range_max
        t[rows] = j.stamps()[ok]
        ok_fields[rows] = np.isfinite(rmin) & np.isfinite(rmax)
        fast[rows] = True
        counts = np.unique(count[ok])
        for c in counts.tolist():
            sel = np.flatnonzero(count[ok] == c)
            r = _scan_rows(j.buf, base[sel] + 32, c, rmin[sel], rmax[sel])
            if len(counts) == 1 and len(sel) == n:
                return (t, r, ok_fields) if with_ok else (t, r)
            for k, i in enumerate(rows[sel].tolist()):
                ranges[i] = r[k]
    for i in np.flatnonzero(~fast).tolist():
        m = bag_io.deserialize(datas[i], "sensor_msgs/msg/LaserScan")
        ranges[i] = _no_return(np.asarray(m.ranges, dtype=np.float32), m.range_min, m.range_max)
        t[i] = _stamp_of(m)
        ok_fields[i] = math.isfinite(m.range_min) and math.isfinite(m.range_max)
    return (t, ranges, ok_fields) if with_ok else (t, ranges)


def _joint_state_names(data) -> tuple[int, list[str], int]:
    """A little-endian JointState's stamp (ns), names and the relative offset of its position
    count; raises ValueError, struct.error, UnicodeDecodeError or IndexError on odd bytes."""
    if data[1] != 0x01:
        raise ValueError("big-endian")
    sec, nsec, flen = struct.unpack_from("<iII", data, 4)
    r = _align(12 + flen, 4)
    (count,) = struct.unpack_from("<I", data, 4 + r)
    r += 4
    names = []
    for _ in range(count):
        (ln,) = struct.unpack_from("<I", data, 4 + r)
        names.append(bytes(data[4 + r + 4:4 + r + 4 + ln - 1]).decode("utf8"))
        r = _align(r + 4 + ln, 4)
    return sec * NS_PER_S + nsec, names, r


def decode_joint_state(data: bytes) -> tuple[int, list[str], np.ndarray]:
    """sensor_msgs/JointState -> (stamp ns, name, position) (velocity and effort are not read)."""
    try:
        stamp, names, r = _joint_state_names(data)
        (npos,) = struct.unpack_from("<I", data, 4 + r)
        r = _align(r + 4, 8)
        if 4 + r + 8 * npos > len(data):
            raise ValueError("short")
        pos = np.frombuffer(data, "<f8", npos, 4 + r).copy()
        return stamp, names, pos
    except (ValueError, struct.error, UnicodeDecodeError, IndexError):
        m = bag_io.deserialize(data, "sensor_msgs/msg/JointState")
        return _stamp_of(m), list(m.name), np.asarray(m.position, dtype=np.float64)


#: JointState layouts (frame id and names) decoded in bulk at most; the rest one by one
MAX_LAYOUTS = 8


def decode_joint_states(datas) -> tuple[np.ndarray, list, list, np.ndarray]:
    """Many sensor_msgs/JointState -> (stamps (N,) ns, names per message, positions per
    message, layout (N,): messages of one layout (the same frame id and names, bytes for bytes,
    and position count) share one names list and their positions are rows of one array; -1:
    decoded alone by :func:`decode_joint_state`). ``datas`` as for :class:`_Joined`; what each
    message gives is what :func:`decode_joint_state` gives for it."""
    n = len(datas)
    stamps = np.zeros(n, np.int64)
    names: list = [None] * n
    pos: list = [None] * n
    layout = np.full(n, -1, np.int64)
    j = _Joined(datas, 16)
    left = np.ones(len(j.rows), bool)
    for k in range(MAX_LAYOUTS):
        if not left.any():
            break
        first = int(np.flatnonzero(left)[0])
        i0 = int(j.rows[first])
        left[first] = False
        try:
            _, tmpl, r = _joint_state_names(datas[i0])
        except (ValueError, struct.error, UnicodeDecodeError, IndexError):
            continue
        words = (4 + r - 12) // 4  # frame id and names, from the frame id's length on (r is 4-aligned)
        cand = np.flatnonzero(left | (np.arange(len(j.rows)) == first))
        cand = cand[j.size[cand] >= 4 + r + 4]
        same = np.all(_rows_at(j.buf, j.base[cand] + 12, "<u4", words) ==
                      _rows_at(j.buf, j.base[[first]] + 12, "<u4", words), axis=1)
        cand = cand[same]
        npos = _u32(j.buf, j.base[cand] + 4 + r)
        rp = _align(r + 4, 8)
        for c in np.unique(npos).tolist():
            sel = cand[(npos == c) & (4 + rp + 8 * c <= j.size[cand])]
            if not len(sel):
                continue
            rows = j.rows[sel]
            vals = _rows_at(j.buf, j.base[sel] + 4 + rp, "<f8", c)
            stamps[rows] = _stamps_at(j, sel)
            shared = list(tmpl)
            for q, i in enumerate(rows.tolist()):
                names[i], pos[i] = shared, vals[q]
            layout[rows] = k * 1024 + c
            left[sel] = False
    for i in np.flatnonzero(layout < 0).tolist():
        stamps[i], names[i], pos[i] = decode_joint_state(datas[i])
    return stamps, names, pos, layout


def _stamps_at(j: _Joined, sel: np.ndarray) -> np.ndarray:
    """The header stamps of messages ``sel`` of ``j``, integer ns."""
    base = j.base[sel]
    sec = value_at(j.buf, base + 4, "<i4").astype(np.int64)
    return sec * NS_PER_S + value_at(j.buf, base + 8, "<u4").astype(np.int64)


def decode_pose_array_xy(data: bytes, msgtype: str) -> np.ndarray:
    """geometry_msgs/PoseArray -> (G, 2) positions x, y."""
    pa = bag_io.deserialize(data, msgtype)
    return np.array([[p.position.x, p.position.y] for p in pa.poses], dtype=np.float64).reshape(-1, 2)
