"""What ``recognizer_node`` publishes, as messages built from plain values: the estimate
(``goal_estimate`` and ``goal_estimate/latest``), the best goal, the goal markers and the
``/diagnostics`` status. No node here: the node decides when, these functions what.
"""

from __future__ import annotations

import re

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from gr_drl_ros.core.bookkeeping import split_ns
from gr_drl_ros.core.scan_denoise import estimate_noise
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


def _sphere(i: int, x: float, y: float) -> Marker:
    s = Marker()
    s.ns, s.id, s.type, s.action = "goal_estimate", i, Marker.SPHERE, Marker.ADD
    s.pose.position.x, s.pose.position.y, s.pose.position.z = float(x), float(y), 0.2
    s.pose.orientation.w = 1.0
    return s


def _label(i: int, x: float, y: float) -> Marker:
    txt = Marker()
    txt.ns, txt.id, txt.type, txt.action = "goal_estimate_text", i, Marker.TEXT_VIEW_FACING, Marker.ADD
    txt.pose.position.x, txt.pose.position.y, txt.pose.position.z = float(x), float(y), 0.8
    txt.pose.orientation.w = 1.0
    txt.scale.z = 0.3
    txt.color.r = txt.color.g = txt.color.b = txt.color.a = 1.0
    return txt


class GoalMarkers:
    """The goal markers of one goal set: a sphere and a label for each of the
    :data:`MAX_MARKER_GOALS` most likely goals (marker id = goal index), sized and coloured by
    the posterior. The messages are built once per goal set and only their stamp, size, colour
    and text change per estimate: building ten ``Marker`` messages anew took about as long as
    the recogniser's update (``recognizer_node`` publishes the array after the estimate).

    Args:
        goals: (G, 2) goal positions.
        ids: G goal ids.
    """

    def __init__(self, goals: np.ndarray, ids):
        self.goals, self.ids = np.asarray(goals, dtype=np.float64), list(ids)
        self._spheres = [_sphere(i, x, y) for i, (x, y) in enumerate(self.goals)]
        self._labels = [_label(i, x, y) for i, (x, y) in enumerate(self.goals)]
        self._clear = Marker()
        self._clear.action = Marker.DELETEALL

    def array(self, header, post: np.ndarray, clear_first: bool) -> MarkerArray:
        """The markers of one estimate. The array starts by deleting the previous markers when
        ``clear_first`` (a new goal set) or when there are more goals than shown, so goals that
        dropped out of the top disappear."""
        arr = MarkerArray()
        many = len(self.goals) > MAX_MARKER_GOALS
        if clear_first or many:
            self._clear.header = header
            arr.markers.append(self._clear)
        shown = np.argsort(-post, kind="stable")[:MAX_MARKER_GOALS] if many else range(len(self.goals))
        for i in shown:
            i, p = int(i), float(post[i])
            s, txt = self._spheres[i], self._labels[i]
            s.header = txt.header = header
            s.scale.x = s.scale.y = s.scale.z = 0.2 + 0.6 * p
            s.color.r, s.color.g, s.color.b, s.color.a = p, 0.3, 1.0 - p, 0.4 + 0.6 * p
            txt.text = f"{self.ids[i]} {p:.2f}"
            arr.markers += [s, txt]
        return arr


def goal_markers(header, goals: np.ndarray, ids, post: np.ndarray, clear_first: bool) -> MarkerArray:
    """:meth:`GoalMarkers.array` of a goal set used once."""
    return GoalMarkers(goals, ids).array(header, post, clear_first)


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


def status_values(rate: float, total: int, latency: list, rec, r, f) -> dict:
    """The recogniser's key-values of the ``/diagnostics`` status: the update rate (per s), the
    updates so far, the sorted ``latency`` (s) of the last period, the recogniser ``rec`` (None
    before a goal set; how many of its updates were prepared ahead), its settings ``r`` and the
    observation filter's ``f``."""
    return {"updates_per_s": f"{rate:.1f}", "updates_total": str(total),
            "updates_prepared": str(0 if rec is None else rec.prepared_updates),
            "latency_ms_p50": f"{1e3 * latency[len(latency) // 2]:.3f}" if latency else "",
            "latency_ms_max": f"{1e3 * latency[-1]:.3f}" if latency else "",
            "goals": str(0 if rec is None else len(rec.goal_ids)), "measure": r.measure,
            "temperature": f"{r.temperature:g}",
            "own_actor_probability": "" if rec is None else f"{rec.own_actor_probability:.3g}",
            "scan_denoise": r.scan_denoise,
            "scan_denoise_active": str(bool(rec is not None and rec.last_scan_filtered)).lower(),
            "observability": f"{f.observability:g}", "noise": f.noise}


def skip_values(skips: dict) -> dict:
    """``skipped_<reason>``: the inputs skipped so far by reason, the reason made a key."""
    return {f"skipped_{re.sub(r'[^a-z0-9]+', '_', k.lower()).strip('_')}": str(n) for k, n in sorted(skips.items())}


def denoise_note(seen, r) -> str:
    """The line that says the observation ``seen``'s scan looked noisy and was filtered (settings ``r``)."""
    noise = float(estimate_noise(np.asarray(seen.ranges, dtype=np.float64)))
    return (f"laser scan at t={seen.t:.3f} s looks noisy (about {noise:.2f} m per beam, "
            f"scan_noise_threshold {r.scan_noise_threshold:g} m): median over {r.scan_median_window} "
            f"beams before pooling (scan_denoise: {r.scan_denoise})")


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

