"""The LeRobot env configs of uncgrasp, in one place (`configs`): importing them registers the gym
ids by entry-point name, so neither MuJoCo nor a robot driver is imported until an env is made."""
