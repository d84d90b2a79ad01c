"""uncgrasp: online suction-grasp learning with uncertainty-driven exploration, as a LeRobot plugin."""

__version__ = "0.1.0"
