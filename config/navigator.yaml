# navigator_node: the observed agent (TD3 actor driving to its goal).
# Defaults live in the code (docs/ros.md lists them); this file only overrides. `/**` matches the
# node under any name and namespace, so the same file serves robot1/, robot2/, ...
# demo.launch.py loads this file first, then its launch arguments (world, true_goal, model).
/**:
  ros__parameters:
    world: test_map        # shipped world name or YAML path; names the goals (read-only)
    goal_name: G1          # goal id of the world; '' = goal_x/goal_y or the `goal` topic (live)
    goal_tolerance: 0.3    # m; the goal is reached below this distance (live, 0.01..5.0)
    frame_id: odom         # frame of goal positions and of true_goal (read-only)
