"""The one place where the simulator's world frame meets the robot base frame.

The cell description (cell.json) and every action live in the robot base frame (panda_link0,
bin floor at z = 0). MuJoCo works in its world frame, where the floor plane is z = 0 and the
base sits on a stand. Both execution modes use the same offset, so a pose means the same
thing with or without the arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Height of the stand top (robot base plane, bin floor) above the simulated floor plane.
STAND_HEIGHT = 0.8


@dataclass(frozen=True)
class BaseFrame:
    """Rigid transform world <- base; here a pure translation (the base is not rotated)."""

    origin_in_world: tuple[float, float, float] = (0.0, 0.0, STAND_HEIGHT)

    @property
    def T_world_base(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = self.origin_in_world
        return T

    def to_world(self, p_base) -> np.ndarray:
        """Points (..., 3) base -> world."""
        return np.asarray(p_base, dtype=np.float64) + np.asarray(self.origin_in_world)

    def to_base(self, p_world) -> np.ndarray:
        """Points (..., 3) world -> base."""
        return np.asarray(p_world, dtype=np.float64) - np.asarray(self.origin_in_world)

    # Directions and rotations are the same in both frames (no rotation between them).
