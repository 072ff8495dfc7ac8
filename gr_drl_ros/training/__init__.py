"""Training of the TD3 navigation policy: the training environment, the trainer and the
Pendulum check of the TD3 implementation."""
