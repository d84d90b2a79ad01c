"""uncgrasp: online suction-grasp learning with uncertainty-driven exploration, as a LeRobot plugin."""

from lerobot_uncgrasp.reproducibility import pin_cpu_kernels

__version__ = "0.1.0"

pin_cpu_kernels()  # before any forward pass: the same episodes on every x86-64 CPU
