"""The suction cell as LeRobot robots: the real Franka cell and its simulation twin.

Kept light: LeRobot's plugin discovery imports `lerobot_uncgrasp.robot.config` (and with it this
package) whether or not the `[real]` or `[sim]` extras are installed, so the robot classes are only
imported when asked for (`make_robot_from_config` looks them up here by name).
"""

import importlib

_LAZY = {
    "FrankaSuctionCell": "lerobot_uncgrasp.robot.franka_suction_cell",
    "FrankaSuctionCellSim": "lerobot_uncgrasp.robot.franka_suction_cell_sim",
    "FrankaSuctionCellConfig": "lerobot_uncgrasp.robot.config",
    "FrankaSuctionCellSimConfig": "lerobot_uncgrasp.robot.config",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
