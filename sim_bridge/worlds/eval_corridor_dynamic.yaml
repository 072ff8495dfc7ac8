# Evaluation map "corridor" (dynamic variant: 3 wandering obstacles). Never used in training, tuning or checkpoint
# selection. A 2 m wide east-west corridor (walls at y = +-1, x = -3.2 .. 4) with offices
# off it: the north-west office (G1) is entered only through a 0.7 m gap, the north-east
# office (G2, G3: 0.85 m apart) through a 1 m door, the south office (G4) through a 1 m door.
# The robot starts in the corridor facing east; G6, at the corridor's west end, is behind it.
name: eval_corridor_dynamic
arena: {x: [-5.0, 5.0], y: [-5.0, 5.0]}
robot: {radius: 0.2, v_max: 0.5, omega_max: 1.0}
laser: {beams: 180, fov: 3.141592653589793, range_min: 0.1, range_max: 7.0}
obstacles:
  # north corridor wall at y = 1.1 (x = -3.2 .. 4.0) with a 0.7 m gap at x = -0.35 .. 0.35
  # and a 1 m door at x = 2.0 .. 3.0
  - {type: box, x: -1.775, y: 1.1, size: [2.85, 0.2]}
  - {type: box, x: 1.175, y: 1.1, size: [1.65, 0.2]}
  - {type: box, x: 3.5, y: 1.1, size: [1.0, 0.2]}
  # the wall between the north offices, x = 1.2, y = 1.2 .. 5
  - {type: box, x: 1.2, y: 3.1, size: [0.2, 3.8]}
  # south corridor wall at y = -1.1 (x = -3.2 .. 4.0) with a 1 m door at x = 1.0 .. 2.0
  - {type: box, x: -1.1, y: -1.1, size: [4.2, 0.2]}
  - {type: box, x: 3.0, y: -1.1, size: [2.0, 0.2]}
  # the north offices' west wall (x = -3.2, y = 1.2 .. 5) closes the north-west office
  - {type: box, x: -3.2, y: 3.1, size: [0.2, 3.8]}
  # office furniture
  - {type: box, x: -1.5, y: 3.6, size: [1.2, 0.6]}
  - {type: cylinder, x: 3.6, y: 2.2, radius: 0.3}
  - {type: box, x: -0.5, y: -3.0, size: [0.6, 1.4]}
  - {type: cylinder, x: 3.2, y: -3.4, radius: 0.35}
goals:
  - {name: G1, x: 0.0, y: 3.8}
  - {name: G2, x: 2.3, y: 3.4}
  - {name: G3, x: 3.1, y: 3.7}
  - {name: G4, x: 1.5, y: -3.6}
  - {name: G5, x: 4.3, y: 0.0}
  - {name: G6, x: -4.3, y: 0.0}
start_region: {x: [-2.6, -1.6], y: [-0.5, 0.5]}
start_yaw: [-0.4, 0.4]
goal_tolerance: 0.3
dt: 0.1
seed: 0
moving_obstacles: {count: 3, radius: 0.2, speed_min: 0.1, speed_max: 0.25, turn_noise: 0.8}
