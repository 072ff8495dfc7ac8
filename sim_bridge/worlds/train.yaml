# The randomised training world: at every reset 3-8 random boxes and cylinders, a random
# free start with a random heading, a random free goal 1-8 m away, and 0-4 moving obstacles
# (the training environment draws the count). No fixed goals: the policy is goal-conditioned.
name: train
arena: {x: [-5.0, 5.0], y: [-5.0, 5.0]}
robot: {radius: 0.2, v_max: 0.5, omega_max: 1.0}
laser: {beams: 180, fov: 3.141592653589793, range_min: 0.1, range_max: 7.0}
random_obstacles: {count_min: 3, count_max: 8, size_min: 0.3, size_max: 1.2}
moving_obstacles: {count: 4, radius: 0.2, speed_min: 0.1, speed_max: 0.25, turn_noise: 0.8}
random_goal_distance: [1.0, 8.0]
goal_tolerance: 0.3
dt: 0.1
seed: 0
