# Evaluation map "clutter" (dynamic variant: 4 wandering obstacles). Never used in training, tuning or checkpoint
# selection. An open floor of scattered cylinders and boxes; a wall of two boxes across the
# middle (y = 1) leaves a 0.75 m gap at x = 0 (the robot is 0.4 m across), the short way to
# G2 and G3 (0.92 m apart). The robot starts below the middle facing north; G5 and G6 lie
# behind it.
name: eval_clutter_dynamic
arena: {x: [-5.0, 5.0], y: [-5.0, 5.0]}
robot: {radius: 0.2, v_max: 0.5, omega_max: 1.0}
laser: {beams: 180, fov: 3.141592653589793, range_min: 0.1, range_max: 7.0}
obstacles:
  - {type: box, x: -1.275, y: 1.0, size: [1.8, 0.4]}
  - {type: box, x: 1.275, y: 1.0, size: [1.8, 0.4]}
  - {type: cylinder, x: -3.2, y: 0.2, radius: 0.4}
  - {type: cylinder, x: 3.3, y: 0.0, radius: 0.35}
  - {type: cylinder, x: -1.6, y: -1.2, radius: 0.3}
  - {type: cylinder, x: 1.7, y: -1.4, radius: 0.3}
  - {type: cylinder, x: -2.0, y: 3.0, radius: 0.35}
  - {type: cylinder, x: 2.2, y: 2.8, radius: 0.3}
  - {type: box, x: -2.8, y: -3.3, size: [0.8, 0.8], yaw: 0.6}
  - {type: box, x: 2.6, y: -3.0, size: [1.0, 0.5], yaw: -0.4}
  - {type: cylinder, x: 0.0, y: 2.7, radius: 0.25}
goals:
  - {name: G1, x: -3.8, y: 3.8}
  - {name: G2, x: -0.4, y: 4.2}
  - {name: G3, x: 0.5, y: 4.0}
  - {name: G4, x: 4.0, y: 2.0}
  - {name: G5, x: 0.5, y: -4.3}
  - {name: G6, x: -4.0, y: -1.8}
start_region: {x: [-0.5, 0.5], y: [-2.5, -1.8]}
start_yaw: [1.07, 2.07]
goal_tolerance: 0.3
dt: 0.1
seed: 0
moving_obstacles: {count: 4, radius: 0.2, speed_min: 0.1, speed_max: 0.25, turn_noise: 0.8}
