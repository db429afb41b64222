"""The models, each equation written once: signals, the robot and its kernels, actuation."""
