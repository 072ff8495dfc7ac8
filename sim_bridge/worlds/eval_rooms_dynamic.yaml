# Evaluation map "rooms" (dynamic variant: 3 wandering obstacles). Never used in training, tuning or checkpoint
# selection. Two rooms split by a wall at x = 0 with two doors: a narrow one (0.75 m, the
# robot is 0.4 m across) at y = 1.5 and a wide one (1.2 m) at y = -2.5. The robot starts in
# the left room facing the wall; G1 and G2 are 0.8 m apart in the right room's upper corner,
# best reached through the narrow door; G4 lies behind the start.
name: eval_rooms_dynamic
arena: {x: [-5.0, 5.0], y: [-5.0, 5.0]}
robot: {radius: 0.2, v_max: 0.5, omega_max: 1.0}
laser: {beams: 180, fov: 3.141592653589793, range_min: 0.1, range_max: 7.0}
obstacles:
  # the dividing wall, y = -5 .. 5 at x = 0, with doors at y = -3.1 .. -1.9 and 1.125 .. 1.875
  - {type: box, x: 0.0, y: -4.05, size: [0.2, 1.9]}
  - {type: box, x: 0.0, y: -0.3875, size: [0.2, 3.025]}
  - {type: box, x: 0.0, y: 3.4375, size: [0.2, 3.125]}
  # furniture
  - {type: cylinder, x: 2.4, y: 0.6, radius: 0.35}
  - {type: box, x: 2.3, y: -2.0, size: [0.9, 0.4]}
  - {type: box, x: -2.2, y: 2.8, size: [1.0, 0.6]}
  - {type: cylinder, x: -2.0, y: -2.2, radius: 0.3}
goals:
  - {name: G1, x: 3.6, y: 3.6}
  - {name: G2, x: 3.6, y: 2.8}
  - {name: G3, x: 3.6, y: -3.6}
  - {name: G4, x: -4.3, y: -1.8}
  - {name: G5, x: 1.2, y: -0.6}
start_region: {x: [-3.2, -2.4], y: [-0.8, 0.8]}
start_yaw: [-0.5, 0.5]
goal_tolerance: 0.3
dt: 0.1
seed: 0
moving_obstacles: {count: 3, radius: 0.2, speed_min: 0.1, speed_max: 0.25, turn_noise: 0.8}
