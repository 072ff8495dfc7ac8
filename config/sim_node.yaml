# Parameters of sim_node (defaults are in code, gr_drl_ros/nodes/sim_params.py; this file only
# overrides). Use: sim_node --ros-args --params-file config/sim_node.yaml
# "/**" matches the node under any name or namespace (several robots share the file).
# The world is left to the code's default (test_map_dynamic) or to the launch file's `world`
# argument. The comment after each parameter is written from the code's table:
# python -m gr_drl_ros.nodes.param_docs --write
/**:
  ros__parameters:
    rate_hz: 10.0            # control rate in Hz of sim time; the world steps 1/rate_hz per step (replaces the world file's dt) (0.1 .. 1000; read-only)
    real_time_factor: 1.0    # sim seconds per wall second; 0 = as fast as possible (0 .. 1000; live)
    seed: 0                  # seed of the world's random draws; episode k uses seed + k (live: at the next ~/reset) (0 .. 2^31-1)
    start_x: .nan            # start x in m (odom frame = world frame); NaN = drawn from the start region (live: at the next ~/reset) (finite in the arena, or NaN)
    start_y: .nan            # start y in m; NaN = drawn from the start region (live: at the next ~/reset) (finite in the arena, or NaN (with start_x))
    start_yaw: .nan          # start heading in rad; NaN = drawn (or the middle of the world's start_yaw range when start_x/start_y are given) (live: at the next ~/reset) (finite or NaN)
    moving_obstacles: -1     # number of moving obstacles; -1 = the world's count (live: at the next ~/reset) (-1 .. 100)
    odom_frame: odom         # frame of the odometry pose (header.frame_id of odom) (non-empty; read-only)
    base_frame: base_link    # robot frame (child_frame_id of odom) (non-empty; read-only)
    laser_frame: base_scan   # frame of the scan (at the robot centre, facing forward) (non-empty; read-only)
    cmd_timeout: 0.5         # a cmd_vel older than this many seconds of sim time counts as zero (0.001 .. 3600; live)
