"""The QoS profiles of every topic of the package, named once (design section 1), and the topic
names (re-exported from :mod:`gr_drl_ros.nodes.topics`).

- ``scan``: the sensor-data profile (best effort, volatile, small depth) on both sides.
- ``odom``, ``cmd_vel``, ``goal_estimate`` and its sub-topics: reliable, depth 10.
- The candidate goal set and the true goal: reliable + transient-local, so a late joiner
  (a recogniser started after the navigator, a recorder) still gets the latest one.
- ``/clock``: reliable, depth 10 (what rclpy's time source subscribes with is compatible).
- ``/tf``: reliable, volatile, depth 100 and ``/tf_static``: reliable, transient-local, depth 1
  (what tf2_ros's broadcasters and listeners use, so RViz and ``tf2_ros`` buffers match).
"""

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

SENSOR_QOS = qos_profile_sensor_data
RELIABLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Topic names live in gr_drl_ros.nodes.topics (no rclpy, so pure cores can use them too).
from gr_drl_ros.nodes.topics import *  # noqa: E402,F401,F403
