"""Topic names of the package, defined once (design section 1). No rclpy: pure cores (bag
evaluation, the evaluator) use them as well as the nodes (which get them through
:mod:`gr_drl_ros.nodes.qos`, together with their QoS profiles).

Names are relative, so namespaces and remapping work; only ``/clock``, ``/tf`` and
``/tf_static`` are absolute (one TF tree for every robot; frame ids carry the namespace).
"""

ODOM = "odom"
SCAN = "scan"
CMD_VEL = "cmd_vel"
CLOCK = "/clock"
TF = "/tf"  #: tf2_msgs/TFMessage, odom -> base_link at the odometry rate
TF_STATIC = "/tf_static"  #: tf2_msgs/TFMessage, base_link -> base_scan, transient-local
COLLISION = "collision"  #: std_msgs/Bool, true at each step the robot touches an obstacle
TRUE_GOAL = "true_goal"  #: geometry_msgs/PoseStamped, the navigator's goal (ground truth)
TRUE_GOAL_NAME = "true_goal/name"  #: std_msgs/String, the id of the true goal ("" if unnamed), latched
NAV_GOAL = "goal"  #: geometry_msgs/PoseStamped, a new goal for the navigator
CANDIDATE_GOALS = "candidate_goals"  #: geometry_msgs/PoseArray, the goal set (transient-local)
GOAL_ESTIMATE = "goal_estimate"
GOAL_ESTIMATE_BEST = "goal_estimate/best"
GOAL_ESTIMATE_MARKERS = "goal_estimate/markers"
#: sensor_msgs/JointState, the latest goal_estimate, latched (transient-local, depth 1): a
#: subscriber that starts at any time, also after the robot has stopped, gets the current estimate
GOAL_ESTIMATE_LATEST = "goal_estimate/latest"
DIAGNOSTICS = "/diagnostics"  #: diagnostic_msgs/DiagnosticArray, about once a second (absolute, as ROS tools expect)
