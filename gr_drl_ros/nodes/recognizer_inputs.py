"""The recogniser node's input subscriptions, and how many publishers each has matched.

The matched count is the middleware's (``rmw_subscription_count_matched_publishers``), not
the graph's: a publisher the ROS graph already lists may not have been matched by this
subscription yet, and until it is, nothing it sends arrives. ``/diagnostics`` reports the
count per input topic, so a launcher (the demo) can start the robot only once the
recogniser hears it, and a user can see which input is not connected.
"""

from __future__ import annotations

import time

from geometry_msgs.msg import PoseArray, Twist, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan

from gr_drl_ros.nodes import qos

#: key prefix of the matched-publisher counts in the recogniser's diagnostics
MATCHED_PREFIX = "publishers_matched_"
#: inputs the recogniser can do without: goals may come from parameters
OPTIONAL_INPUTS = (qos.CANDIDATE_GOALS,)


def subscribe_inputs(node, pose_source: str, action_source: str, stamped_cmd: bool) -> dict:
    """Create ``node``'s subscriptions (its ``_on_*`` callbacks); {topic: subscription}."""
    subs = {}
    if pose_source == "tf":
        if action_source != "cmd_vel":
            raise ValueError("pose_source 'tf' needs action_source 'cmd_vel' (a transform carries no twist)")
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            raise ValueError("pose_source 'tf' needs the tf2_msgs package (tools/build_tf2_msgs.sh "
                             "builds it into a venv)") from None
        subs[qos.TF] = node.create_subscription(TFMessage, qos.TF, node._on_tf, qos.TF_QOS)
    else:
        subs[qos.ODOM] = node.create_subscription(Odometry, qos.ODOM, node._on_odom, qos.RELIABLE_QOS)
    subs[qos.SCAN] = node.create_subscription(LaserScan, qos.SCAN, node._on_scan, qos.SENSOR_QOS)
    if action_source == "cmd_vel":
        msg_type, cb = (TwistStamped, node._on_cmd_stamped) if stamped_cmd else (Twist, node._on_cmd)
        subs[qos.CMD_VEL] = node.create_subscription(msg_type, qos.CMD_VEL, cb, qos.RELIABLE_QOS)
    subs[qos.CANDIDATE_GOALS] = node.create_subscription(PoseArray, qos.CANDIDATE_GOALS, node._on_goals,
                                                         qos.LATCHED_QOS)
    return subs


def matched_key(topic: str) -> str:
    """The diagnostics key of ``topic``'s matched-publisher count (``/tf`` -> ``..._tf``)."""
    return MATCHED_PREFIX + topic.strip("/").replace("/", "_")


def matched_counts(subs: dict) -> dict:
    """{diagnostics key: matched publishers, as text} for every input subscription."""
    return {matched_key(topic): str(sub.get_publisher_count()) for topic, sub in subs.items()}


def matched_inputs(values) -> dict:
    """{topic key (``odom``, ``scan``, ...): matched publishers} from a diagnostics status's
    ``KeyValue`` list; keys that do not parse are left out."""
    out = {}
    for kv in values:
        if kv.key.startswith(MATCHED_PREFIX):
            try:
                out[kv.key[len(MATCHED_PREFIX):]] = int(kv.value)
            except ValueError:
                pass
    return out


def unmatched_required(matched: dict) -> list[str]:
    """The required inputs (not :data:`OPTIONAL_INPUTS`) of a :func:`matched_inputs` dict that
    have no matched publisher."""
    optional = {matched_key(t)[len(MATCHED_PREFIX):] for t in OPTIONAL_INPUTS}
    return [topic for topic, n in matched.items() if n == 0 and topic not in optional]


#: seconds (wall time) an input may go without a matched publisher before the node says so
UNMATCHED_WARN_S = 5.0


class InputWatch:
    """Says which sensor or command input has had no matched publisher for
    :data:`UNMATCHED_WARN_S` seconds, and why that may be: nothing publishes the topic (a
    remapping is missing), or something does but does not match (another message type, such as
    a ``TwistStamped`` ``cmd_vel`` for a ``Twist`` subscription, or an incompatible QoS). The
    goal set topic is left out: goals may come from parameters."""

    def __init__(self, node, subs: dict, clock=time.monotonic):
        self.node, self.clock = node, clock
        self.subs = {t: s for t, s in subs.items() if t not in OPTIONAL_INPUTS}
        now = clock()
        self.since = {t: now for t in self.subs}  #: since when each input has had no match

    def problems(self) -> list[tuple[str, str]]:
        """(topic, text) for each input unmatched for at least :data:`UNMATCHED_WARN_S` s."""
        now, out = self.clock(), []
        for topic, sub in self.subs.items():
            if sub.get_publisher_count() > 0:
                self.since[topic] = now
                continue
            waited = now - self.since[topic]
            if waited >= UNMATCHED_WARN_S:
                out.append((topic, self._why(topic, sub, waited)))
        return out

    def _why(self, topic: str, sub, waited: float) -> str:
        name = self.node.resolve_topic_name(topic)
        mine = sub.msg_type.__module__.split(".")[0] + "/msg/" + sub.msg_type.__name__
        listed = self.node.get_publishers_info_by_topic(name)
        if not listed:
            return (f"no publisher on '{name}' for {waited:.0f} s: no estimates without it (is the robot's "
                    f"topic named otherwise? remap it with --ros-args -r {topic}:=THE_TOPIC)")
        types = sorted({i.topic_type for i in listed})
        hint = ""
        if topic == qos.CMD_VEL and mine.endswith("/Twist") and any(t.endswith("/TwistStamped") for t in types):
            hint = "; set the parameter enable_stamped_cmd_vel to true for stamped commands"
        elif topic == qos.CMD_VEL and mine.endswith("/TwistStamped") and any(t.endswith("/Twist") for t in types):
            hint = "; set the parameter enable_stamped_cmd_vel to false for plain Twist commands"
        return (f"'{name}' has {len(listed)} publisher{'s' * (len(listed) != 1)} ({', '.join(types)}) but none "
                f"matched this subscription ({mine}) for {waited:.0f} s: another message type or an "
                f"incompatible QoS{hint}")
