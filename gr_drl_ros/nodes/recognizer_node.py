"""``recognizer_node``: live GR_DRL goal recognition (paper section 3, Algorithm 2) on ROS 2.

Inputs:
- ``odom`` (nav_msgs/Odometry, reliable): pose (and, for ``action_source: odom_twist``, the
  twist as the applied action); or, with ``pose_source: tf`` for a robot whose odometry topic
  is not available, ``/tf`` (tf2_msgs/TFMessage): the transform ``frame_id -> base_frame``
  gives the pose and its stamp;
- ``scan`` (sensor_msgs/LaserScan, sensor-data QoS);
- ``cmd_vel`` (geometry_msgs/Twist, or geometry_msgs/TwistStamped with
  ``enable_stamped_cmd_vel``, reliable; ``linear.x``, ``angular.z``): the observed action, for
  ``action_source: cmd_vel`` (default); a stamped command pairs with the odometry and scan of
  its own stamp;
- ``candidate_goals`` (geometry_msgs/PoseArray, transient-local): the goal set; the latest
  of this topic and the ``goals``/``goal_ids`` parameters wins.

One update per control step. Pairing, time rules and goal ids are
:class:`gr_drl_ros.core.bookkeeping.Bookkeeper`'s (the same code ``evaluate bag`` runs over a
bag): a ``cmd_vel`` is paired with the latest odometry and the scan of that stamp (waiting for
it when the command comes first), the previous command is the previous ``cmd_vel`` (clamped;
(0, 0) at the start and after a reset), the observation time is the odometry stamp, and no two
estimates share a stamp. With ``odom_twist``: at odometry k the twist of k is the action taken
in the state of odometry k - 1; the observation time is the stamp of k - 1.

Outputs, one per delivered observation (filters drop some):
- ``goal_estimate`` (sensor_msgs/JointState): ``header.stamp`` = observation time,
  ``header.frame_id`` = the odometry frame, ``name`` = goal ids, ``position`` = posterior
  P(g | O) (sums to 1), ``velocity`` = running score per goal, ``effort`` = this step's score
  per goal (units of the measure);
- ``goal_estimate/best`` (geometry_msgs/PoseStamped): the most likely goal;
- ``goal_estimate/markers`` (visualization_msgs/MarkerArray): a sphere per goal sized and
  coloured by its probability, and a text label ``id p``;
- ``goal_estimate/latest`` (sensor_msgs/JointState, transient-local, depth 1): the same
  estimate, latched, so a subscriber that starts late (after the robot stopped) reads the
  current one at once.

About once a second (wall time) ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) says how
the recogniser is doing: updates per second, processing latency, the goal set size, whether
laser denoising is active, how many inputs were skipped, by reason, and how many publishers
each input subscription has matched (``publishers_matched_odom`` ...: 0 means nothing sent
there arrives yet).

All computing is in :mod:`gr_drl_ros.core.bookkeeping`, :mod:`gr_drl_ros.core.recognizer` and
:mod:`gr_drl_ros.core.filters`; this file
converts messages. Bad input (non-finite poses or commands, wrong-length scans, out-of-order
stamps, bad goal sets, observations before any goal set) gives a throttled warning and is
skipped; a bad model exits at start with one line and exit code 2.
"""

from __future__ import annotations

import math
import re
import sys
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterNotDeclaredException, ParameterUninitializedException
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState, LaserScan
from visualization_msgs.msg import MarkerArray

from gr_drl_ros.nodes.params import declare
from gr_drl_ros.nodes.process import run_node
from gr_drl_ros.nodes.recognizer_inputs import InputWatch, matched_counts, subscribe_inputs
from gr_drl_ros.nodes.recognizer_outputs import (GoalMarkers, best_goal, denoise_note, diagnostics, estimate,
                                               own_actor_note, skip_values, status_values)
from gr_drl_ros.nodes.recognizer_params import POSE_SOURCES, SPECS
from gr_drl_ros import paths
from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.conversions import (first_non_finite, odom_pose, odom_problem, quaternion_to_yaw,
                                          scan_problem, scan_ranges)
from gr_drl_ros.core.bookkeeping import ACTION_SOURCES, NS_PER_S, Bookkeeper, stamp_ns
from gr_drl_ros.core.filters import FilterConfig, ObservationFilter
from gr_drl_ros.core.recognizer import Observation, Recognizer, RecognizerConfig, check_goals
from gr_drl_ros.core.td3 import ModelLoadError, load_policy

WARN_S = 2.0
#: seconds between two notes that noisy scans are being median-filtered
DENOISE_NOTE_S = 30.0
#: the fields of a transform that must be finite
TF_FINITE_FIELDS = tuple(f"transform.{part}" for part in ("translation.x", "translation.y", "translation.z", "rotation.x",
                                                          "rotation.y", "rotation.z", "rotation.w"))
#: seconds (wall time) between two warnings about one input without a matched publisher
UNMATCHED_NOTE_S = 30.0
#: seconds (wall time) between two /diagnostics messages
DIAGNOSTICS_S = 1.0


def _tolerance_ns(cfg: RecognizerConfig) -> int:
    return int(round(cfg.reorder_tolerance_s * NS_PER_S))


def _stamp_s(msg) -> str:
    return f"{stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec) / NS_PER_S:.3f}"


def _scaled_prior(prior) -> tuple:
    """Prior weights divided by the largest, so that their sum cannot overflow (huge but finite
    weights would otherwise normalise to 0 and give NaN posteriors); the normalised prior is
    unchanged. Non-positive or non-finite weights are left for RecognizerConfig to refuse."""
    p = [float(x) for x in prior]
    top = max(p)
    if not (math.isfinite(top) and top > 0.0 and all(math.isfinite(x) and x > 0.0 for x in p)):
        return tuple(p)
    return tuple(x / top for x in p)


def _kind(problem) -> str:
    """A throttling key for a problem message: one per kind of problem (decimals collapsed,
    nan/inf and integers such as beam counts kept)."""
    return re.sub(r"-?\d+\.\d+(e[-+]?\d+)?", "#", str(problem))


@dataclass(frozen=True)
class RecognizerParams:
    """The node's parameters (declared from :data:`~gr_drl_ros.nodes.recognizer_params.SPECS`)."""

    model: str
    action_source: str
    frame_id: str
    goals: tuple
    goal_ids: tuple
    recognizer: RecognizerConfig
    filter: FilterConfig
    publish_markers: bool
    max_goals: int


_REC_FIELDS = ("measure", "temperature", "prior", "forgetting", "sigma", "critic_head", "reorder_tolerance_s",
               "scan_denoise", "scan_median_window", "scan_noise_threshold", "score_floor", "beta", "action_grid",
               "progress_weight", "hold_below", "own_actor_prior", "own_actor_sigma", "distance_weight",
               "advantage_weight")
_FILTER_FIELDS = {"observability": "observability", "filter_mode": "mode", "noise": "noise", "snr_db": "snr_db",
                  "filter_seed": "seed", "noise_channels": "channels", "outage_steps": "outage_steps"}


class RecognizerNode(Node):
    """The online recogniser as a ROS 2 node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("recognizer_node", **kwargs)
        self._warned: dict[str, tuple[float, int]] = {}
        self._declare()
        self.params = self._read()  # raises ValueError naming a bad parameter
        import torch

        torch.set_num_threads(1)  # small batched MLP passes; threads only add jitter
        try:
            model_path = paths.resolve(self.params.model)
        except (FileNotFoundError, OSError) as e:
            raise ModelLoadError(f"model file not found: {e}") from None
        self.policy = load_policy(model_path)
        self.spec = self.policy.spec

        self.rec: Optional[Recognizer] = None
        self.filter = ObservationFilter(self.params.filter)
        self._markers: Optional[GoalMarkers] = None  # those of the goal set installed, built when first needed
        self._markers_reset = True
        self.book = Bookkeeper(self.spec, _tolerance_ns(self.params.recognizer), self.params.action_source,
                               on_observation=self._observe, on_skip=self._skipped, on_restart=self._restarted)
        self._frame = self.params.frame_id
        self.updates = 0
        self._own_said: Optional[str] = None  # what the own-actor check last said in this run

        self._skips: dict[str, int] = {}
        self._latency_s: list[float] = []
        self._updates_reported = 0
        self.est_pub = self.create_publisher(JointState, qos.GOAL_ESTIMATE, qos.RELIABLE_QOS)
        self.latest_pub = self.create_publisher(JointState, qos.GOAL_ESTIMATE_LATEST, qos.LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, qos.DIAGNOSTICS, qos.RELIABLE_QOS)
        self.best_pub = self.create_publisher(PoseStamped, qos.GOAL_ESTIMATE_BEST, qos.RELIABLE_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, qos.GOAL_ESTIMATE_MARKERS, qos.RELIABLE_QOS)
        self.pose_source = str(self.get_parameter("pose_source").value)
        self.base_frame = str(self.get_parameter("base_frame").value)
        if self.pose_source not in POSE_SOURCES:
            raise ValueError(f"pose_source '{self.pose_source}' is not one of {', '.join(POSE_SOURCES)}")
        self.stamped_cmd = bool(self.get_parameter("enable_stamped_cmd_vel").value)
        self._inputs = subscribe_inputs(self, self.pose_source, self.params.action_source, self.stamped_cmd)
        self._watch = InputWatch(self, self._inputs)
        # diagnostics pace themselves by wall time: a paused or replayed clock must not hide them
        self.create_timer(DIAGNOSTICS_S, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        self._set_known_goals()
        if self.params.goals:
            self._install_goals(np.reshape(self.params.goals, (-1, 2)), list(self.params.goal_ids) or None,
                                "parameters")
        else:
            self.get_logger().info(f"no candidate goals yet: set 'goals' or publish on '{qos.CANDIDATE_GOALS}'")
        r = self.params.recognizer
        self.get_logger().info(
            f"model {self.policy.path} ({self.spec.beams} beams); action from {self.params.action_source}; "
            f"measure {r.measure}, temperature {r.temperature:g}"
            + (f", forgetting {r.forgetting:g}" if r.forgetting else "")
            + (f", score floor {r.floor:g}" if r.floor else "") + "; filter observability "
            f"{self.params.filter.observability:g} ({self.params.filter.mode}), noise {self.params.filter.noise}")

    # ---- parameters ---------------------------------------------------------------------------

    def _declare(self) -> None:
        """Every parameter of :data:`~gr_drl_ros.nodes.recognizer_params.SPECS`, with its descriptor;
        rclpy refuses a start-up value of the wrong type or out of range, :meth:`_read` the rest."""
        declare(self, SPECS, strict=True)

    def _warn(self, key: str, text, every_s: float = WARN_S, info: bool = False) -> None:
        """A warning (or ``info``) throttled per kind of problem (``key``) to one per
        ``every_s``, so that one flooding problem does not hide another; says how many were
        suppressed since the last one of its kind. ``text``: a string, or a function that
        makes it (called only when the message is logged)."""
        now = time.monotonic()
        last, hidden = self._warned.get(key, (-math.inf, 0))
        if now - last < every_s:
            self._warned[key] = (last, hidden + 1)
            return
        self._warned[key] = (now, 0)
        more = f" ({hidden} more like this in the last {now - last:.0f} s)" if hidden else ""
        text = text() if callable(text) else text
        # two call sites: rclpy refuses one call site logging at two severities
        if info:
            self.get_logger().info(text + more)
        else:
            self.get_logger().warning(text + more)

    def _value(self, name: str, overrides: dict):
        if name in overrides:
            return overrides[name]
        try:
            return self.get_parameter(name).value
        except (ParameterUninitializedException, ParameterNotDeclaredException):
            return None

    def _read(self, overrides: Optional[dict] = None) -> RecognizerParams:
        """Parameters (with ``overrides`` applied) as one frozen dataclass.

        Raises:
            ValueError: naming the parameter and value.
        """
        o = overrides or {}
        v = lambda n: self._value(n, o)  # noqa: E731
        src = str(v("action_source"))
        if src not in ACTION_SOURCES:
            raise ValueError(f"action_source '{src}' is not one of {', '.join(ACTION_SOURCES)}")
        max_goals = v("max_goals")
        if isinstance(max_goals, bool) or not isinstance(max_goals, int) or max_goals < 1:
            raise ValueError(f"max_goals {max_goals!r} must be a positive integer")
        if len(v("goals") or ()) > 2 * max_goals:
            raise ValueError(f"goals has {len(v('goals')) // 2} goals, more than max_goals={max_goals}")
        goals = tuple(float(x) for x in (v("goals") or ()))
        ids = tuple(str(x) for x in (v("goal_ids") or ()))
        if len(goals) % 2:
            raise ValueError(f"goals has {len(goals)} numbers; it must be x, y pairs")
        if goals:
            try:
                check_goals(np.reshape(goals, (-1, 2)), ids or None)
            except ValueError as e:
                raise ValueError(f"goals/goal_ids: {e}") from None
        elif ids:
            raise ValueError(f"goal_ids {list(ids)} given without goals")
        prior = v("prior")
        if prior is None or isinstance(prior, (bytes, bytearray)) and not prior:
            prior = []
        if isinstance(prior, (str, bytes, bool, int, float)) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in prior):
            raise ValueError(f"prior must be a list of positive numbers (one per goal), got {prior!r}")
        rec_kw = {n: v(n) for n in _REC_FIELDS}
        rec_kw["prior"] = _scaled_prior(prior) if prior else None
        rec_kw = {k: (float(x) if isinstance(x, (int, float)) and k not in ("prior", "scan_median_window", "action_grid") else x) for k, x in rec_kw.items()}
        try:
            rcfg = RecognizerConfig(**rec_kw)
        except (TypeError, ValueError) as e:
            raise ValueError(str(e)) from None
        fkw = {field: v(name) for name, field in _FILTER_FIELDS.items()}
        fkw["channels"] = tuple(fkw["channels"] or ())
        fkw["seed"] = int(fkw["seed"])
        for k in ("observability", "snr_db", "outage_steps"):
            fkw[k] = float(fkw[k])
        try:
            fcfg = FilterConfig(**fkw)
        except (TypeError, ValueError) as e:
            raise ValueError(str(e)) from None
        return RecognizerParams(model=str(v("model")), action_source=src, frame_id=str(v("frame_id")),
                                goals=goals, goal_ids=ids, recognizer=rcfg, filter=fcfg,
                                publish_markers=bool(v("publish_markers")), max_goals=max_goals)

    def _validate(self, params) -> SetParametersResult:
        # rclpy undeclares a dynamically typed parameter (``prior``) set to NOT_SET; the node
        # reads every parameter, so it must stay declared
        unset = [q.name for q in params if q.type_ == Parameter.Type.NOT_SET]
        if unset:
            return SetParametersResult(successful=False, reason=f"parameter '{unset[0]}' cannot be unset "
                                       "(undeclared); give it a value (prior: [] for uniform)")
        try:
            p = self._read({q.name: q.value for q in params})
            n_goals = len(p.goals) // 2 if any(q.name == "goals" for q in params) or self.rec is None \
                else len(self.rec.goal_ids)
            if p.recognizer.prior is not None and n_goals and len(p.recognizer.prior) != n_goals:
                raise ValueError(f"prior has {len(p.recognizer.prior)} weights for {n_goals} goals")
        except (TypeError, ValueError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply(self, params) -> None:
        changed = {q.name for q in params}
        old = self.params
        self.params = self._read()
        if changed & {"goals", "goal_ids"}:
            self._set_known_goals()
            if self.params.goals:
                self._install_goals(np.reshape(self.params.goals, (-1, 2)), list(self.params.goal_ids) or None,
                                    "parameters")
        self.book.reorder_tolerance_ns = _tolerance_ns(self.params.recognizer)
        if self.rec is not None and self.params.recognizer != old.recognizer:
            try:
                self.rec.configure(self.params.recognizer)
            except ValueError as e:  # a prior that no longer fits a goal set from the topic
                self.get_logger().warning(f"recogniser config not applied: {e}")
        if self.params.filter != old.filter:
            self.filter = ObservationFilter(self.params.filter)
        self.get_logger().info(f"parameters changed: {', '.join(sorted(changed))}")

    # ---- goals --------------------------------------------------------------------------------

    def _install_goals(self, goals: np.ndarray, ids: Optional[list], source: str, from_topic: bool = False) -> bool:
        """Validate and install a goal set (``from_topic``: ids matched to the parameter goals
        by the bookkeeper); a changed set restarts the observer. Returns whether it changed."""
        try:
            g, checked = check_goals(goals, ids)
            change = self.book.goal_set(g, None if from_topic else checked)
            if change is None:
                return False
            g, ids = change
            if self.rec is None:
                self.rec = Recognizer(self.policy, g, self.params.recognizer, ids)
            else:
                self.rec.set_goals(g, ids)
        except ValueError as e:
            self._warn("goals " + _kind(e), f"candidate goals from {source} refused: {e}")
            return False
        self._markers, self._markers_reset = None, True
        self.get_logger().info(f"{len(g)} candidate goals from {source}: "
                               + ", ".join(f"{i} ({x:.2f}, {y:.2f})" for i, (x, y) in zip(self.rec.goal_ids, g)))
        return True

    def _set_known_goals(self) -> None:
        known = np.reshape(self.params.goals, (-1, 2)) if self.params.goals else None
        self.book.set_known_goals(known, list(self.params.goal_ids) or None)

    def _on_goals(self, msg: PoseArray) -> None:
        if len(msg.poses) > self.params.max_goals:  # refused before anything of its size is built
            self._warn("goals max", f"candidate goals from topic '{qos.CANDIDATE_GOALS}' refused: "
                                    f"{len(msg.poses)} goals, more than max_goals={self.params.max_goals}")
            return
        g = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)
        if msg.header.frame_id and msg.header.frame_id != self._frame:
            self._warn("frame", f"candidate goals in frame '{msg.header.frame_id}', odometry in "
                               f"'{self._frame}'; using them as given (no TF here)")
        self._install_goals(g, None, f"topic '{qos.CANDIDATE_GOALS}'", from_topic=True)

    def _restarted(self, reason: str) -> None:
        """The bookkeeper restarted the observer: scores and filter streams start over."""
        if reason.startswith(("time went back", "odometry time went back")):
            self._warn("timeback", f"{reason}: recogniser reset")
        if self.rec is not None:
            self.rec.reset()
        self.filter.reset()

    # ---- inputs -------------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        bad = odom_problem(msg)
        if bad:  # before conversion: an infinite quaternion component can still give a finite yaw
            self._warn("odom " + bad, f"odom at t={_stamp_s(msg)} s: {bad} is not finite; skipped")
            return
        tw = msg.twist.twist
        if msg.header.frame_id:
            self._frame = msg.header.frame_id
        st = msg.header.stamp
        self.book.odometry(stamp_ns(st.sec, st.nanosec), odom_pose(msg), (tw.linear.x, tw.angular.z))
        self._prepare_next()

    def _on_tf(self, msg) -> None:
        """The robot pose from a transform ``frame_id -> base_frame`` (frames compared without
        a leading slash); other transforms are ignored."""
        for tf in msg.transforms:
            if tf.child_frame_id.lstrip("/") != self.base_frame.lstrip("/"):
                continue
            if tf.header.frame_id.lstrip("/") != self.params.frame_id.lstrip("/"):
                self._warn("tf frame", f"/tf: {tf.header.frame_id} -> {tf.child_frame_id} is not from frame_id "
                                       f"'{self.params.frame_id}'; skipped")
                continue
            p, q = tf.transform.translation, tf.transform.rotation
            bad = first_non_finite(TF_FINITE_FIELDS, (p.x, p.y, p.z, q.x, q.y, q.z, q.w))
            if bad:
                self._warn("tf " + bad, f"/tf at t={_stamp_s(tf)} s: {bad} is not finite; skipped")
                continue
            st = tf.header.stamp
            self.book.odometry(stamp_ns(st.sec, st.nanosec), (p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w)))
            self._prepare_next()

    def _on_scan(self, msg: LaserScan) -> None:
        bad = scan_problem(msg)
        if bad:
            self._warn("scan " + bad, f"scan at t={_stamp_s(msg)} s: {bad} is not finite; skipped")
            return
        st = msg.header.stamp
        self.book.scan(stamp_ns(st.sec, st.nanosec), scan_ranges(msg))
        self._prepare_next()

    def _prepare_next(self) -> None:
        """With odometry and scan of a step in, do the part of its update that the command
        does not enter (:meth:`Recognizer.prepare`), so that the estimate follows the command
        sooner; not under a filter that changes what the recogniser sees."""
        if self.rec is not None and self.params.filter.passthrough:
            nxt = self.book.next_state()
            if nxt is not None:
                self.rec.prepare(*nxt)

    def _on_cmd(self, msg: Twist) -> None:
        self.book.command(float(msg.linear.x), float(msg.angular.z))

    def _on_cmd_stamped(self, msg: TwistStamped) -> None:
        st = msg.header.stamp
        self.book.command(float(msg.twist.linear.x), float(msg.twist.angular.z), stamp_ns(st.sec, st.nanosec))

    def _skipped(self, kind: str, text: str) -> None:
        self._skips[kind] = self._skips.get(kind, 0) + 1
        if kind == "waiting":
            self.get_logger().info(text, throttle_duration_sec=5.0)
        else:
            self._warn(_kind(text) if kind == "invalid" else kind, text)

    # ---- the update ---------------------------------------------------------------------------

    def _observe(self, stamp: int, obs: Observation) -> None:
        """Filter, update and publish one observation from the bookkeeper."""
        started = time.perf_counter()
        if self.rec is None:
            self._skips["no goal set"] = self._skips.get("no goal set", 0) + 1
            self._warn("nogoals", f"observation at t={obs.t:.3f} s before any candidate goal set "
                                  f"(parameter 'goals' or topic '{qos.CANDIDATE_GOALS}'); skipped")
            return
        seen = obs if self.params.filter.passthrough else self.filter.apply(obs)
        if seen is None:
            return
        try:
            post = self.rec.update(seen)
        except ValueError as e:
            self._warn("score", f"observation at t={obs.t:.3f} s not scored: {e}")
            return
        self.updates += 1
        self._note_own_actor()
        if self.rec.last_scan_filtered:
            self._warn("denoise", lambda: denoise_note(seen, self.params.recognizer), every_s=DENOISE_NOTE_S,
                       info=True)
        self._publish(stamp, post)
        self._latency_s.append(time.perf_counter() - started)

    def _note_own_actor(self) -> None:
        """One line when the own-actor check makes up its mind in a run (``own_actor_note``)."""
        if self.params.recognizer.own_actor_prior > 0.0:
            n = self.rec.n_updates
            text, self._own_said = own_actor_note(self.rec.own_actor_probability, n, self.params.recognizer.measure,
                                                  None if n <= 1 else self._own_said)
            if text:
                self.get_logger().info(text)

    def _publish_diagnostics(self) -> None:
        """One DiagnosticStatus: what a user needs to see why estimates stop or look wrong."""
        latency = sorted(self._latency_s)
        self._latency_s = []
        updates = self.updates - self._updates_reported
        self._updates_reported = self.updates
        goals = 0 if self.rec is None else len(self.rec.goal_ids)
        values = status_values(updates / DIAGNOSTICS_S, self.updates, latency, self.rec, self.params.recognizer,
                               self.params.filter)
        values.update(matched_counts(self._inputs))
        for topic, text in self._watch.problems():
            self._warn(f"unmatched {topic}", text, every_s=UNMATCHED_NOTE_S)
        values.update(skip_values(self._skips))
        self.diag_pub.publish(diagnostics(self.get_fully_qualified_name(), self.get_clock().now().to_msg(),
                                          values, goals, updates))

    def _publish(self, stamp: int, post: np.ndarray) -> None:
        rec = self.rec
        msg = estimate(stamp, self._frame, rec.goal_ids, post, rec.scores, rec.last_step_scores)
        self.est_pub.publish(msg)
        self.latest_pub.publish(msg)
        self.best_pub.publish(best_goal(msg.header, rec.goals, post))
        # markers only for someone who listens (RViz): building and sending them cost as much as the update
        if self.params.publish_markers and self.marker_pub.get_subscription_count() > 0:
            if self._markers is None:
                self._markers = GoalMarkers(rec.goals, rec.goal_ids)
            self.marker_pub.publish(self._markers.array(msg.header, post, self._markers_reset))
            self._markers_reset = False


def main(args=None) -> int:
    """Run the node; exit code 2 on a bad model or parameter."""
    def report(e: Exception) -> None:
        print(f"recognizer_node: error: {e}", file=sys.stderr, flush=True)

    return run_node(RecognizerNode, (ModelLoadError, ValueError), report, args, leave_fast=True)


if __name__ == "__main__":
    sys.exit(main())
