# TrainConfig of the run that produced gr_drl_td3.pt (seed 0); reward weights below
train_config:
  seed: 0
  total_steps: 120000
  start_steps: 10000
  guided_fraction: 0.5
  updates_per_step: 1.0
  expl_noise: 0.2
  max_episode_steps: 300
  buffer_size: 1000000
  eval_every: 10000
  eval_episodes: 40
  worlds:
  - - train
    - 0.75
  - - test_map_dynamic
    - 0.25
  eval_worlds:
  - train
  - test_map_dynamic
  hidden1: 256
  hidden2: 256
  batch_size: 128
  gamma: 0.99
  tau: 0.005
  lr_actor: 0.0003
  lr_critic: 0.0003
  policy_noise: 0.2
  noise_clip: 0.5
  policy_delay: 2
  threads: 1
reward:
  r_goal: 100.0
  r_coll: -100.0
  progress: 1.0
  speed: 0.1
  turn: 0.1
  proximity: 0.5
  proximity_range: 0.5
