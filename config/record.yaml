# record_bag: what the demo records (docs/ros.md has every parameter). All read-only: they shape
# the bag being written. Defaults live in the code; this file only overrides. `/**` matches the
# node under any namespace; relative topic names resolve in that namespace (robot1/odom, ...).
# The bag directory comes from demo.launch.py's `bag` argument (parameter `output`).
/**:
  ros__parameters:
    topics: [odom, scan, cmd_vel, /clock, collision, true_goal, true_goal/name, candidate_goals,
             goal_estimate, goal_estimate/best, goal_estimate/markers]
    flush_interval: 1.0      # seconds between flushes: the most a SIGKILL can lose
