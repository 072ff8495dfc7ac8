# record_bag: what the demo records (README.md "Parameters" has every parameter). All read-only: they shape
# the bag being written. Defaults live in the code; this file only overrides. `/**` matches the
# node under any namespace; relative topic names resolve in that namespace (robot1/odom, ...).
# The bag directory comes from demo.launch.py's `bag` argument (parameter `output`).
# The comment after each parameter is written from the code's table:
# python -m gr_drl_ros.nodes.param_docs --write
/**:
  ros__parameters:
    topics: [odom, scan, cmd_vel, /clock, collision, true_goal, true_goal/name, candidate_goals, goal_estimate, goal_estimate/best, goal_estimate/markers]  # topics to record; relative names resolve in the node namespace (topic names; relative ones resolve in the namespace; read-only)
    flush_interval: 1.0      # seconds between flushes to disk (the most a SIGKILL can lose) (0.01 .. 60; read-only)
