"""Any cell robot (real or twin) as the gymnasium grasp env the online run and `lerobot-eval` use.

`--env.type=uncgrasp_cell --env.robot.type=franka_suction_cell` (or `franka_suction_cell_sim`)
gives the same observation, action and info contract as the twin's `uncgrasp_bin` env, but every
step goes through the LeRobot `Robot` interface: so the online pipeline and the evaluation run on
the real cell by changing the env config. One step is one grasp; reward 1 when the vacuum held.

Bins: on the twin `reset(seed)` drops a new bin; on the real cell `reset()` asks the operator to
refill the bin when it is clear (key source injectable; without a terminal it goes on at once).
"""

from __future__ import annotations

import logging

import gymnasium as gym
import numpy as np

from lerobot_uncgrasp.cell.grasp import GraspRefused
from lerobot_uncgrasp.envs.configs import grasp_env_spaces, with_grasp_metrics
from lerobot_uncgrasp.robot.observation import observation_to_maps

logger = logging.getLogger(__name__)


class CellRobotEnv(gym.Env):
    """A cell robot as a one-grasp-per-step env. Observation: `{"pixels": {"color": (H, W, 3) uint8},
    "height": (1, H, W), "valid_mask": (1, H, W) float32}`; `last_maps` / `last_frame` as the twin env."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(self, robot_config=None, robot=None, max_attempts: int = 25, render_mode: str | None = "rgb_array", keys=None):
        if (robot_config is None) == (robot is None):
            raise ValueError("Give exactly one of robot_config or robot")
        if max_attempts < 1:
            raise ValueError(f"max_attempts must be at least 1, got {max_attempts}")
        if robot is None:
            from lerobot.robots.utils import make_robot_from_config

            robot = make_robot_from_config(robot_config)
        if hasattr(robot.config, "auto_refill"):
            robot.config.auto_refill = False  # the env ends the episode on a clear bin; reset() refills
        self.robot = robot
        self.max_attempts = int(max_attempts)
        self._max_episode_steps = self.max_attempts  # read by lerobot-eval's rollout
        self.render_mode = render_mode
        self.keys = keys
        self.observation_space, self.action_space = grasp_env_spaces(robot.grid, robot.cell)
        self.task_description = "Pick every object out of the bin with the suction cup."
        self.attempts = 0
        self.last_maps = None
        self.last_frame = None
        self._last_obs = None

    def _observe(self) -> dict:
        obs = self.robot.get_observation()
        self._last_obs = obs
        # The robot's own maps of this observation when it keeps them (both cell robots do): no way
        # back from the observation's layout.
        maps = getattr(self.robot, "last_maps", None)
        self.last_maps = maps if maps is not None else observation_to_maps(obs)
        if "observation.images.camera_color" in obs:
            self.last_frame = (obs["observation.images.camera_color"], obs["observation.camera_depth"])
        return self.last_maps.to_env_observation()

    def _remaining(self) -> int:
        return int(self.robot.objects_remaining) if hasattr(self.robot, "objects_remaining") else -1

    def _info(self, outcome=None, refused_reason: str = "", clear: bool = False) -> dict:
        info = {
            "is_success": bool(clear),
            "grasp_success": bool(outcome.success) if outcome is not None else False,
            "objects_total": int(self.robot.objects_total) if hasattr(self.robot, "objects_total") else -1,
            "objects_remaining": self._remaining(),
            "refused": bool(refused_reason),
            "refusal_reason": refused_reason,
            "attempts": self.attempts,
        }
        if outcome is not None and not refused_reason:
            info["failure_reason"] = "" if outcome.success else (outcome.error or outcome.note)
            info["error"] = outcome.error
        return with_grasp_metrics(info)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        robot = self.robot
        if getattr(robot, "fault", None) is not None and robot.is_connected:
            logger.warning("Reconnecting the faulted cell (%s)", robot.fault)
            robot.disconnect()
        if not robot.is_connected:
            robot.connect()
        if hasattr(robot, "reset_bin"):
            robot.reset_bin(seed)
            obs = self._observe()
        else:
            obs = self._observe()
            if robot.bin_clear(self._last_obs):
                from lerobot_uncgrasp.robot.record import terminal_keys

                (self.keys or terminal_keys)("The bin is clear: refill it, then press Enter:")
                obs = self._observe()
        self.attempts = 0
        return obs, self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        if action.shape != (5,):
            raise ValueError(f"Expected a (5,) grasp action (x, y, z, alpha, beta), got shape {np.shape(action)}")
        refused = ""
        try:
            self.robot.send_action(action)
        except GraspRefused as e:
            refused = str(e)
        outcome = self.robot.last_outcome
        self.attempts += 1
        remaining = self._remaining()
        obs = self._observe()
        clear = remaining == 0 if remaining >= 0 else bool(self.robot.bin_clear(self._last_obs))
        truncated = (not clear) and self.attempts >= self.max_attempts
        return obs, float(outcome.reward), clear, truncated, self._info(outcome, refused, clear)

    def render(self):
        if self.last_frame is not None:
            return self.last_frame[0]
        return None if self.last_maps is None else self.last_maps.color  # without raw frames: the top-down map

    def close(self):
        if self.robot.is_connected:
            self.robot.disconnect()

