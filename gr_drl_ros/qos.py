"""The QoS profiles of every topic of the package, named once (design section 1).

- ``scan``: the sensor-data profile (best effort, volatile, small depth) on both sides.
- ``odom``, ``cmd_vel``, ``goal_estimate`` and its sub-topics: reliable, depth 10.
- The candidate goal set and the true goal: reliable + transient-local, so a late joiner
  (a recogniser started after the navigator, a recorder) still gets the latest one.
- ``/clock``: reliable, depth 10 (what rclpy's time source subscribes with is compatible).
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

# Topic names (relative, so namespaces and remapping work; only /clock is absolute).
ODOM = "odom"
SCAN = "scan"
CMD_VEL = "cmd_vel"
CLOCK = "/clock"
COLLISION = "collision"  #: std_msgs/Bool, true at each step the robot touches an obstacle
TRUE_GOAL = "true_goal"  #: geometry_msgs/PoseStamped, the navigator's goal (ground truth)
TRUE_GOAL_NAME = "true_goal/name"  #: std_msgs/String, the id of the true goal ("" if unnamed), latched
NAV_GOAL = "goal"  #: geometry_msgs/PoseStamped, a new goal for the navigator
CANDIDATE_GOALS = "candidate_goals"  #: geometry_msgs/PoseArray, the goal set (transient-local)
GOAL_ESTIMATE = "goal_estimate"
GOAL_ESTIMATE_BEST = "goal_estimate/best"
GOAL_ESTIMATE_MARKERS = "goal_estimate/markers"
