"""The gymnasium env of the twin: one step is one grasp attempt.

Observation (so that `lerobot-eval` keeps it through `preprocess_observation`):
`{"pixels": {"color": (H, W, 3) uint8}, "height": (1, H, W) float32, "valid_mask": (1, H, W) float32}`,
the top-down maps of the shared perception path (`TopDownMaps.to_env_observation()`). The raw frame is
`env.unwrapped.last_frame` (color, depth) and the maps `env.unwrapped.last_maps`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.envs.configs import BIN_TASKS, grasp_env_spaces, with_grasp_metrics
from lerobot_uncgrasp.sim.camera import D415DepthModel
from lerobot_uncgrasp.sim.scene import BinScene, SceneConfig


class UncGraspBinEnv(gym.Env):
    """Bin picking with a suction cup. Action (5,) float32: x, y, z [m, base frame], alpha, beta [rad].

    Reward 1 for a held grasp, 0 otherwise; terminated when the bin is clear, truncated after
    `max_attempts`. Refused actions (NaN, outside the workspace or limits, unreachable) give reward 0,
    move nothing and set `info["refused"]` and `info["refusal_reason"]`. `reset` options: `object_set`,
    `num_objects`, and `sensor_seed` (the same scene under another draw of camera noise).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        task: str = "regular",
        mode: str = "floating",
        num_objects: int | tuple[int, int] = (10, 17),
        max_attempts: int = 25,
        map_height: int = 96,
        map_width: int = 128,
        camera_width: int = 640,
        camera_height: int = 480,
        render_mode: str | None = "rgb_array",
        cell: str | None = None,
        fps: int = 1,
        depth_sees_clear_objects: bool = False,
    ):
        if task not in BIN_TASKS:
            raise ValueError(f"Unknown task {task!r}; choose one of {BIN_TASKS}")
        if max_attempts < 1:
            raise ValueError(f"max_attempts must be at least 1, got {max_attempts}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if isinstance(num_objects, int):
            num_objects = (num_objects, num_objects)
        self.task = task
        self.max_attempts = int(max_attempts)
        self._max_episode_steps = self.max_attempts  # read by lerobot-eval's rollout
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": fps}
        cell_spec = load_cell(cell) if cell else load_cell()
        self.scene = BinScene(
            SceneConfig(mode=mode, object_set=task, num_objects=tuple(num_objects), camera_width=camera_width,
                        camera_height=camera_height, map_height=map_height, map_width=map_width,
                        depth_model=D415DepthModel(see_through=not depth_sees_clear_objects)),
            cell=cell_spec,
        )
        self.observation_space, self.action_space = grasp_env_spaces(self.scene.grid, cell_spec)
        self.attempts = 0
        self.successes = 0
        self.task_description = f"Pick every object out of the bin with the suction cup ({task} objects)."

    @property
    def last_frame(self):
        return self.scene.last_frame

    @property
    def last_maps(self):
        return self.scene.last_maps

    def _obs(self):
        maps = self.scene.observe()
        return maps.to_env_observation()

    def _info(self, outcome=None, target_class: str | None = None):
        s = self.scene
        info = {
            "is_success": s.objects_remaining == 0,
            "grasp_success": bool(outcome.success) if outcome else False,
            "objects_total": s.objects_total,  # in the bin after settling
            "objects_remaining": s.objects_remaining,
            "objects_picked": s.objects_picked,
            # Per object class (ObjectSpec.object_class): the attempt's target (the object the cup
            # sealed on, else the one its axis met first; "" for none) and the bin's counts.
            "object_class": target_class or "",
            "objects_total_by_class": s.objects_by_class("present"),
            "objects_picked_by_class": s.objects_by_class("picked"),
            "refused": bool(outcome.refused) if outcome else False,
            "refusal_reason": outcome.reason if outcome and outcome.refused else "",
            "attempts": self.attempts,
        }
        if outcome is not None and not outcome.refused:
            info["failure_reason"] = "" if outcome.success else outcome.reason
        return with_grasp_metrics(info)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        scene_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self.scene.reset(seed=scene_seed, object_set=options.get("object_set"), num_objects=options.get("num_objects"),
                         sensor_seed=options.get("sensor_seed"))
        self.attempts = 0
        self.successes = 0
        return self._obs(), self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        if action.shape != (5,):
            raise ValueError(f"Expected a (5,) grasp action (x, y, z, alpha, beta), got shape {np.shape(action)}")
        target = self.scene.target_object(action)
        outcome = self.scene.execute_grasp(action)
        if outcome.sealed:
            target = outcome.object_id
        self.attempts += 1
        self.successes += int(outcome.success)
        obs = self._obs()
        terminated = self.scene.objects_remaining == 0
        truncated = (not terminated) and self.attempts >= self.max_attempts
        return obs, float(outcome.success), terminated, truncated, self._info(outcome, self.scene.object_class_of(target))

    def render(self):
        if self.scene.last_frame is None:
            return None
        return self.scene.last_frame[0]

    def close(self):
        self.scene.close()
