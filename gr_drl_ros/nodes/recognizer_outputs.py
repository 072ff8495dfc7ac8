"""What ``recognizer_node`` publishes, as messages built from plain values: the estimate
(``goal_estimate`` and ``goal_estimate/latest``), the best goal, the goal markers and the
``/diagnostics`` status. No node here: the node decides when, these functions what.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from gr_drl_ros.core.bookkeeping import split_ns
from gr_drl_ros.nodes.recognizer_params import MAX_MARKER_GOALS


def estimate(stamp_ns: int, frame_id: str, ids, post: np.ndarray, scores: np.ndarray,
             step_scores: np.ndarray) -> JointState:
    """The posterior as ``sensor_msgs/JointState``: ``name`` the goal ids, ``position`` the
    probabilities, ``velocity`` the running scores, ``effort`` the last step's scores."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = split_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.name = list(ids)
    msg.position = post.tolist()
    msg.velocity = scores.tolist()
    msg.effort = step_scores.tolist()
    return msg


def best_goal(header, goals: np.ndarray, post: np.ndarray) -> PoseStamped:
    """The most likely goal's position (the first of equals)."""
    b = int(np.argmax(post))
    best = PoseStamped()
    best.header = header
    best.pose.position.x, best.pose.position.y = float(goals[b, 0]), float(goals[b, 1])
    best.pose.orientation.w = 1.0
    return best


def _sphere(header, i: int, x: float, y: float, p: float) -> Marker:
    s = Marker()
    s.header, s.ns, s.id, s.type, s.action = header, "goal_estimate", i, Marker.SPHERE, Marker.ADD
    s.pose.position.x, s.pose.position.y, s.pose.position.z = float(x), float(y), 0.2
    s.pose.orientation.w = 1.0
    s.scale.x = s.scale.y = s.scale.z = 0.2 + 0.6 * p
    s.color.r, s.color.g, s.color.b, s.color.a = p, 0.3, 1.0 - p, 0.4 + 0.6 * p
    return s


def _label(header, i: int, x: float, y: float, text: str) -> Marker:
    txt = Marker()
    txt.header, txt.ns, txt.id, txt.type, txt.action = header, "goal_estimate_text", i, \
        Marker.TEXT_VIEW_FACING, Marker.ADD
    txt.pose.position.x, txt.pose.position.y, txt.pose.position.z = float(x), float(y), 0.8
    txt.pose.orientation.w = 1.0
    txt.scale.z = 0.3
    txt.color.r = txt.color.g = txt.color.b = txt.color.a = 1.0
    txt.text = text
    return txt


def goal_markers(header, goals: np.ndarray, ids, post: np.ndarray, clear_first: bool) -> MarkerArray:
    """A sphere and a label for each of the :data:`MAX_MARKER_GOALS` most likely goals
    (marker id = goal index). The array starts by deleting the previous markers when
    ``clear_first`` (a new goal set) or when there are more goals than that, so goals that
    dropped out of the top disappear."""
    arr = MarkerArray()
    many = len(goals) > MAX_MARKER_GOALS
    if clear_first or many:
        clear = Marker()
        clear.header = header
        clear.action = Marker.DELETEALL
        arr.markers.append(clear)
    shown = np.argsort(-post, kind="stable")[:MAX_MARKER_GOALS] if many else range(len(goals))
    for i in shown:
        i = int(i)
        (x, y), p = goals[i], float(post[i])
        arr.markers += [_sphere(header, i, x, y, p), _label(header, i, x, y, f"{ids[i]} {p:.2f}")]
    return arr


def diagnostics(node_name: str, stamp, values: dict, goals: int, updates: int) -> DiagnosticArray:
    """One ``DiagnosticStatus`` named ``<node>: goal recognition``: WARN without a goal set,
    else OK, with the number of estimates in the last second and ``values`` as key-values."""
    status = DiagnosticStatus(name=f"{node_name}: goal recognition", hardware_id=node_name)
    if goals == 0:
        status.level, status.message = DiagnosticStatus.WARN, "no candidate goal set"
    elif updates == 0:
        status.level, status.message = DiagnosticStatus.OK, "no observation in the last second"
    else:
        status.level, status.message = DiagnosticStatus.OK, f"{updates} estimates in the last second"
    status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [status]
    return msg


def own_actor_note(p_own: float, n: int, measure: str, said) -> tuple:
    """(the line to log or None, what has now been said) for the own-actor check after ``n``
    observations of a run, given what was said in it (None, ``own`` or ``other``): a line when
    the robot is taken for the model's own actor, and when the check decides against it."""
    obs = f"{n} observation{'s' * (n != 1)}"
    if p_own > 0.99 and said != "own":
        return (f"own-actor check: the observed robot drives with this model's own actor (P {p_own:.3f} after "
                f"{obs}): publishing the actor's answer"), "own"
    if p_own == 0.0 and said != "other":
        return (f"own-actor check: the observed robot is not this model's own actor (decided after {obs}): "
                f"publishing the {measure} posterior"), "other"
    return None, said

