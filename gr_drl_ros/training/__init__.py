"""Training of the TD3 navigation policy: the training environment (nav_env, a gymnasium.Env),
the agent as training runs it (agent), the trainer and ``train_td3`` (train), the multi-seed
learning curves (curves), the collapse diagnosis (diagnose) and the Pendulum check of the TD3
implementation (validate_td3). The training worlds come from sim_bridge.world_family."""
