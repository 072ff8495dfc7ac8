"""A recorded bag as the arrays offline recognition needs: ``odom``, ``scan``, ``cmd_vel`` and
``candidate_goals`` in the recorder's receive order, decoded straight from their CDR bytes
(vectorised with numpy; rosbags' deserialiser is the fallback for anything unusual, e.g.
big-endian data), and the bag's true goal and recorded ``goal_estimate``. No rclpy.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gr_drl_ros.bags import io as bag_io
from gr_drl_ros.bags.cdr import (decode_joint_states, decode_odoms, decode_pose_array_xy,
                                 decode_scans, decode_twist_stampeds, decode_twists)
from gr_drl_ros.bags.table import Spans
from gr_drl_ros.core.bookkeeping import NS_PER_S
from gr_drl_ros.nodes.topics import (CANDIDATE_GOALS, CMD_VEL, GOAL_ESTIMATE, ODOM, SCAN, TRUE_GOAL,
                                     TRUE_GOAL_NAME)

log = logging.getLogger(__name__)

REQUIRED = (ODOM, SCAN, CMD_VEL)

#: event kinds of :attr:`BagData.kinds`
KIND_ODOM, KIND_SCAN, KIND_CMD, KIND_GOALS = 0, 1, 2, 3



@dataclass
class BagData:
    """What a bag holds for recognition, decoded; ``kinds``/``index`` give the receive order."""

    path: str
    kinds: np.ndarray  #: (E,) int8 event kinds in receive order: KIND_ODOM, KIND_SCAN, KIND_CMD, KIND_GOALS
    index: np.ndarray  #: (E,) index of each event into its kind's arrays
    odom_ns: np.ndarray  #: (No,) odometry stamps, integer ns
    odom_poses: np.ndarray  #: (No, 3)
    scan_ns: np.ndarray  #: (Ns,) scan stamps, integer ns
    #: (Ns, beams) array of ranges when every scan has the same beam count, else a list of arrays
    scans: object
    cmds: np.ndarray  #: (K, 2) every cmd_vel (v, omega), in receive order
    cmd_ns: Optional[np.ndarray]  #: (K,) stamps of stamped commands (TwistStamped), None for Twist
    cmd_recv: np.ndarray  #: (K,) their receive times, ns
    goal_sets: list  #: (receive ns, (G, 2)) of every candidate_goals message
    true_goal: Optional[tuple]
    true_goal_name: str
    estimates: list = field(default_factory=list)  #: recorded goal_estimate messages, decoded
    problems: list = field(default_factory=list)
    #: (No,) / (Ns,) whether the fields that must be finite are (bags.cdr.ODOM_FINITE_FIELDS, ...);
    #: None: all are. The node skips such a message before conversion, and so does the evaluation.
    odom_ok: Optional[np.ndarray] = None
    scan_ok: Optional[np.ndarray] = None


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
    tab = bag.table
    # each stream's event kind (-1: not one of the recogniser's inputs), then the events in
    # receive order and each one's index among its kind, without a step per message
    kind_of = {names[ODOM]: KIND_ODOM, names[SCAN]: KIND_SCAN, names[CMD_VEL]: KIND_CMD,
               names[CANDIDATE_GOALS]: KIND_GOALS}
    lut = np.array([kind_of.get(topic, -1) for topic, _ in bag.streams], np.int8)
    rows = np.flatnonzero(lut[tab.stream] >= 0)
    kinds = lut[tab.stream[rows]]
    index = np.empty(len(rows), np.int64)
    of_kind = {}
    for k in (KIND_ODOM, KIND_SCAN, KIND_CMD, KIND_GOALS):
        sel = kinds == k
        index[sel] = np.arange(int(sel.sum()))
        of_kind[k] = rows[sel]
    streams = {k: Spans(tab.buf, tab.start[of_kind[k]], tab.end[of_kind[k]]) for k in (KIND_ODOM, KIND_SCAN, KIND_CMD)}
    cmd_recv = tab.log[of_kind[KIND_CMD]]
    cmd_type = bag.streams[tab.stream[of_kind[KIND_CMD][-1]]][1] if len(of_kind[KIND_CMD]) else ""
    goal_sets = [(int(tab.log[i]), decode_pose_array_xy(tab.data(i), bag.streams[tab.stream[i]][1]))
                 for i in of_kind[KIND_GOALS].tolist()]
    true_goal, true_name = None, ""
    for m in bag.messages([names[TRUE_GOAL]]):  # the last one holds
        ps = bag_io.deserialize(m.data, m.msgtype)
        true_goal = (ps.pose.position.x, ps.pose.position.y)
    for m in bag.messages([names[TRUE_GOAL_NAME]]):
        true_name = bag_io.deserialize(m.data, m.msgtype).data
    est_rows = bag.rows([names[GOAL_ESTIMATE]])
    est_ok = np.array([bag.streams[k][1] == JOINT_STATE for k in tab.stream[est_rows].tolist()], bool)
    for k in tab.stream[est_rows[~est_ok]].tolist():
        log.warning("goal_estimate of type %s is not understood; skipped", bag.streams[k][1])
    est_rows = est_rows[est_ok] if len(est_rows) else est_rows
    estimates = Estimates.decode(Spans(tab.buf, tab.start[est_rows], tab.end[est_rows]), tab.log[est_rows])
    odom_ns, odom_poses, odom_ok = decode_odoms(streams[KIND_ODOM], with_ok=True)
    scan_ns, scans, scan_ok = decode_scans(streams[KIND_SCAN], with_ok=True)
    if isinstance(scans, list) and scans and len({len(r) for r in scans}) == 1:
        scans = np.stack(scans)  # one beam count (the usual bag): one array, indexed without a loop
    cmd_ns = None
    if cmd_type == "geometry_msgs/msg/TwistStamped":
        cmd_ns, cmds = decode_twist_stampeds(streams[KIND_CMD])
    else:
        cmds = decode_twists(streams[KIND_CMD])
    return BagData(str(path), kinds, index,
                   odom_ns, odom_poses, scan_ns, scans, cmds.reshape(-1, 2), cmd_ns,
                   cmd_recv.astype(np.int64), goal_sets, true_goal, true_name,
                   estimates, list(bag.problems), odom_ok, scan_ok)


JOINT_STATE = "sensor_msgs/msg/JointState"


class Estimates(Sequence):
    """Recorded ``goal_estimate`` messages (sensor_msgs/JointState: ``name`` = goal ids,
    ``position`` = posterior, ``header.stamp`` = observation time), decoded: as arrays
    (``stamp_ns``, ``recv_ns``, ``t`` in s; ``ids`` and ``p`` per message, ``layout`` as
    :func:`gr_drl_ros.bags.cdr.decode_joint_states` gives it), and item by item as dicts with
    ``t``, ``stamp_ns``, ``recv_ns``, ``ids``, ``p``."""

    def __init__(self, stamp_ns: np.ndarray, recv_ns: np.ndarray, ids: list, p: list, layout: np.ndarray):
        self.stamp_ns, self.recv_ns = np.asarray(stamp_ns, np.int64), np.asarray(recv_ns, np.int64)
        self.t = self.stamp_ns / NS_PER_S
        self.ids, self.p, self.layout = ids, p, np.asarray(layout, np.int64)

    @classmethod
    def decode(cls, datas, recv_ns) -> "Estimates":
        stamps, ids, p, layout = decode_joint_states(datas)
        return cls(stamps, recv_ns, ids, p, layout)

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        return {"t": float(self.t[i]), "stamp_ns": int(self.stamp_ns[i]), "recv_ns": int(self.recv_ns[i]),
                "ids": self.ids[i], "p": self.p[i]}


def decode_estimates(msgs: list) -> Estimates:
    """Recorded ``goal_estimate`` messages (:class:`gr_drl_ros.bags.io.BagMessage`) ->
    :class:`Estimates`. Messages of another type than JointState are skipped with a warning."""
    keep = []
    for m in msgs:
        if m.msgtype != JOINT_STATE:
            log.warning("goal_estimate of type %s is not understood; skipped", m.msgtype)
            continue
        keep.append(m)
    return Estimates.decode([m.data for m in keep], np.array([m.timestamp for m in keep], np.int64))
