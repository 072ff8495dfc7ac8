# The fixed test map (dynamic variant: four wandering obstacles), in the spirit of Figure 7a of Fang et al. 2023:
# the robot starts on the left; five candidate goals G1..G5 fan out on the right, with
# obstacles between start and goals so that paths to neighbouring goals share a prefix.
name: test_map_dynamic
arena: {x: [-5.0, 5.0], y: [-5.0, 5.0]}
robot: {radius: 0.2, v_max: 0.5, omega_max: 1.0}
laser: {beams: 180, fov: 3.141592653589793, range_min: 0.1, range_max: 7.0}
obstacles:
  - {type: box, x: 0.0, y: 0.0, size: [1.0, 1.4]}
  - {type: box, x: 1.8, y: 2.6, size: [0.6, 1.2]}
  - {type: box, x: 1.8, y: -2.6, size: [0.6, 1.2]}
  - {type: cylinder, x: -1.8, y: 1.6, radius: 0.4}
  - {type: cylinder, x: -1.8, y: -1.6, radius: 0.4}
  - {type: box, x: 2.6, y: 0.0, size: [0.4, 0.8]}
  - {type: cylinder, x: -3.0, y: 3.6, radius: 0.3}
goals:
  - {name: G1, x: 3.6, y: 3.8}
  - {name: G2, x: 4.0, y: 1.4}
  - {name: G3, x: 4.0, y: -1.4}
  - {name: G4, x: 3.6, y: -3.8}
  - {name: G5, x: 0.4, y: 4.2}
start_region: {x: [-4.3, -3.5], y: [-1.0, 1.0]}
start_yaw: [-0.5, 0.5]
goal_tolerance: 0.3
dt: 0.1
seed: 0
moving_obstacles: {count: 4, radius: 0.2, speed_min: 0.1, speed_max: 0.25, turn_noise: 0.8}
