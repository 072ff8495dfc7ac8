"""The mathematics of GR_DRL: state building, TD3 networks and checkpoints, the recogniser,
observation filters, the laser denoiser, metrics and the cost-based baseline.

Nothing here imports rclpy, message packages or another subpackage of gr_drl_ros
(``test/test_layout.py`` walks the imports), so the live node and the offline evaluator run
the same code and every piece can be tested alone.
"""
