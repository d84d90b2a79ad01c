"""Registers everything uncgrasp adds to LeRobot: the policy, the twin env and the robots.

Each part is imported lazily by name so that a missing optional extra (say `[real]`) never
stops the others from registering.
"""

from __future__ import annotations

import importlib
import logging

_PARTS = (
    "lerobot_uncgrasp.policy.configuration_uncgrasp",  # PreTrainedConfig "uncgrasp"
    "lerobot_uncgrasp.envs.configs",  # EnvConfig "uncgrasp_bin" and its gym ids
    "lerobot_uncgrasp.robot.config",  # RobotConfigs "franka_suction_cell", "franka_suction_cell_sim"
)


def register_all() -> None:
    for module in _PARTS:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name != module:
                raise
            logging.getLogger(__name__).debug("uncgrasp part %s is not built yet", module)
