# Parameters of sim_node (defaults are in code, gr_drl_ros/nodes/sim_node.py; this file only
# overrides). Use: sim_node --ros-args --params-file config/sim_node.yaml
# "/**" matches the node under any name or namespace (several robots share the file).
/**:
  ros__parameters:
    world: test_map            # shipped name (test_map, test_map_dynamic, train) or a YAML path
    rate_hz: 10.0              # control rate; the world steps 1/rate_hz of sim time per step
    real_time_factor: 1.0      # 0.0 = as fast as possible (live)
    seed: 0                    # episode k after k resets uses seed + k (live, at next reset)
    start_x: .nan              # NaN = drawn from the world's start region (live, at next reset)
    start_y: .nan
    start_yaw: .nan
    moving_obstacles: -1       # -1 = the world's count (live, at next reset)
    odom_frame: odom
    base_frame: base_link
    laser_frame: base_scan
    cmd_timeout: 0.5           # s of sim time; an older cmd_vel counts as zero (live)
