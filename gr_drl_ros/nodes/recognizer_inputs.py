"""The recogniser node's input subscriptions, and how many publishers each has matched.

The matched count is the middleware's (``rmw_subscription_count_matched_publishers``), not
the graph's: a publisher the ROS graph already lists may not have been matched by this
subscription yet, and until it is, nothing it sends arrives. ``/diagnostics`` reports the
count per input topic, so a launcher (the demo) can start the robot only once the
recogniser hears it, and a user can see which input is not connected.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseArray, Twist, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan

from gr_drl_ros.nodes import qos

#: key prefix of the matched-publisher counts in the recogniser's diagnostics
MATCHED_PREFIX = "publishers_matched_"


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
