# navigator_node: the observed agent (TD3 actor driving to its goal).
# Defaults live in the code (README.md "Parameters" lists them); this file only overrides. `/**` matches the
# node under any name and namespace, so the same file serves robot1/, robot2/, ...
# demo.launch.py loads this file first, then its launch arguments (world, true_goal, model);
# without them the world is the code's default, the simulator's (test_map_dynamic).
# The comment after each parameter is written from the code's table:
# python -m gr_drl_ros.nodes.param_docs --write
/**:
  ros__parameters:
    goal_name: G1            # goal id in the world file (e.g. G3); '' = use goal_x/goal_y (a goal id of world, or ''; live)
    goal_tolerance: 0.3      # the goal is reached below this distance (m) (0.01 .. 5; live)
    frame_id: odom           # frame of goal positions and of true_goal (read-only)
