"""The LeRobot `EnvConfig`s of uncgrasp: "uncgrasp_bin" (the twin; tasks regular / hard / mixed)
and "uncgrasp_cell" (any cell robot, real or twin, as a grasp env).

`lerobot-eval --env.type=uncgrasp_bin --env.task=hard --policy.path=<checkpoint>` builds the gym
env `uncgrasp_bin/<task>` (registered on import of this module). Its observation is the top-down
maps as they are: `pixels/color` (H, W, 3) uint8, `height` and `valid_mask` (1, H, W) float32, which
LeRobot's `preprocess_observation` turns into the policy's OBS_COLOR, OBS_HEIGHT and OBS_MASK
(it passes extra observation keys through under `observation.<key>`), so no env processor step
has to unpack anything.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import PolicyProcessorPipeline
from lerobot.robots.config import RobotConfig

from lerobot_uncgrasp.constants import ACTION, ENV_HEIGHT, ENV_MASK, OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig, SuctionCellConfig

BIN_ENV_TYPE = "uncgrasp_bin"
BIN_TASKS = ("regular", "hard", "mixed", "transparent")  # the twin's object sets
CELL_ENV_TYPE = "uncgrasp_cell"
CELL_ROBOT_TYPES = ("franka_suction_cell", "franka_suction_cell_sim")
# Entry points by name: registering the gym ids imports neither the simulator nor the robot drivers.
BIN_ENTRY_POINT = "lerobot_uncgrasp.sim.env:UncGraspBinEnv"
CELL_ENTRY_POINT = "lerobot_uncgrasp.robot.env:CellRobotEnv"


def cell_gym_id(robot_type: str) -> str:
    return f"{CELL_ENV_TYPE}/{robot_type}"


def register_gym_envs() -> None:
    """Register `uncgrasp_bin/{regular,hard,mixed}` and `uncgrasp_cell/<robot type>` with gymnasium (idempotent)."""
    for task in BIN_TASKS:
        env_id = f"{BIN_ENV_TYPE}/{task}"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=BIN_ENTRY_POINT, kwargs={"task": task}, disable_env_checker=True)
    for robot_type in CELL_ROBOT_TYPES:
        if cell_gym_id(robot_type) not in gym.registry:
            gym.register(id=cell_gym_id(robot_type), entry_point=CELL_ENTRY_POINT, disable_env_checker=True)


# The numeric info of a grasp step that LeRobot's vector envs pass on to `lerobot-eval` (0.7 keeps
# only `is_success` and `info["metrics"]` of an env's info).
GRASP_METRICS = ("grasp_success", "objects_total", "objects_remaining", "refused", "attempts")


def with_grasp_metrics(info: dict) -> dict:
    """`info` with `info["metrics"]`: its GRASP_METRICS as floats."""
    info["metrics"] = {name: float(info[name]) for name in GRASP_METRICS if name in info}
    return info


def grasp_env_spaces(grid, cell) -> tuple[gym.spaces.Dict, gym.spaces.Box]:
    """Observation and action spaces of an env over the top-down maps of `grid` (a WorkspaceGrid)
    whose grasps (x, y, z, alpha, beta) are bounded by the workspace and the `cell`'s limits."""
    import numpy as np
    from gymnasium import spaces

    H, W = grid.shape
    observation_space = spaces.Dict({
        "pixels": spaces.Dict({"color": spaces.Box(0, 255, (H, W, 3), dtype=np.uint8)}),
        ENV_HEIGHT: spaces.Box(-1.0, 2.0, (1, H, W), dtype=np.float32),  # metres above the bin floor
        ENV_MASK: spaces.Box(0.0, 1.0, (1, H, W), dtype=np.float32),
    })
    z_lo, z_hi = cell.grasp_z_limits
    t = cell.max_tilt
    from lerobot_uncgrasp.cell.grasp import grasp_action_space

    # A Box whose members also keep the combined tilt within the cell's max_tilt (check_grasp's limits).
    action_space = grasp_action_space(
        low=np.array([grid.x_min, grid.y_min, z_lo, -t, -t], dtype=np.float32),
        high=np.array([grid.x_max, grid.y_max, z_hi, t, t], dtype=np.float32),
        max_tilt=t,
    )
    return observation_space, action_space


def map_env_features(height: int, width: int) -> tuple[dict[str, PolicyFeature], dict[str, str]]:
    """`features` and `features_map` of an env that serves the top-down maps (twin or cell robot)."""
    features = {
        ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,)),
        "pixels/color": PolicyFeature(type=FeatureType.VISUAL, shape=(height, width, 3)),
        ENV_HEIGHT: PolicyFeature(type=FeatureType.STATE, shape=(1, height, width)),
        ENV_MASK: PolicyFeature(type=FeatureType.STATE, shape=(1, height, width)),
    }
    features_map = {ACTION: ACTION, "pixels/color": OBS_COLOR, ENV_HEIGHT: OBS_HEIGHT, ENV_MASK: OBS_MASK}
    return features, features_map


def map_env_processors():
    """The env pre/post processors: none needed (the env serves the maps in the policy's keys)."""
    return PolicyProcessorPipeline(steps=[]), PolicyProcessorPipeline(steps=[])


@EnvConfig.register_subclass(BIN_ENV_TYPE)
@dataclass
class UncGraspBinEnvConfig(EnvConfig):
    """The simulated suction cell. One env step is one grasp attempt (fps only paces videos).

    The defaults are the paper's evaluation bin (17 hard objects, 25 attempts), so a command that
    overrides only, say, `--env.camera_width` still evaluates on it."""

    task: str | None = "hard"  # regular | hard | mixed | transparent
    fps: int = 2
    mode: str = "floating"  # floating (mocap cup) | arm (robosuite Panda + OSC)
    num_objects: int = 17  # objects dropped per scene (the paper's evaluation scenes)
    max_num_objects: int | None = None  # if set, each scene draws uniformly in [num_objects, max_num_objects]
    max_attempts: int = 25
    map_height: int = 96
    map_width: int = 128
    camera_width: int = 640
    camera_height: int = 480
    cell: str | None = None  # a folder under robots/ or a path; None = franka_suction_cell
    # An ablation of the twin's camera: true, clear objects get their surface's depth instead of what lies behind
    # them (the D415's see-through, which costs every policy 13-15 points of success, docs/results/failure_memory).
    depth_sees_clear_objects: bool = False
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        if self.task not in BIN_TASKS:
            raise ValueError(f"env.task must be one of {BIN_TASKS}, got {self.task!r}")
        if self.mode not in ("floating", "arm"):
            raise ValueError(f"env.mode must be 'floating' or 'arm', got {self.mode!r}")
        if self.max_num_objects is not None and self.max_num_objects < self.num_objects:
            raise ValueError(f"max_num_objects ({self.max_num_objects}) < num_objects ({self.num_objects})")
        self.features, self.features_map = map_env_features(self.map_height, self.map_width)

    @property
    def package_name(self) -> str:
        return "lerobot_uncgrasp.envs.configs"

    @property
    def gym_id(self) -> str:
        return f"{BIN_ENV_TYPE}/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        n = self.num_objects if self.max_num_objects is None else (self.num_objects, self.max_num_objects)
        return {
            "mode": self.mode, "num_objects": n, "max_attempts": self.max_attempts,
            "map_height": self.map_height, "map_width": self.map_width,
            "camera_width": self.camera_width, "camera_height": self.camera_height,
            "cell": self.cell, "fps": self.fps, "render_mode": "rgb_array",
            "depth_sees_clear_objects": self.depth_sees_clear_objects,
        }

    def get_env_processors(self):
        return map_env_processors()


@EnvConfig.register_subclass(CELL_ENV_TYPE)
@dataclass
class UncGraspCellEnvConfig(EnvConfig):
    """A cell robot (real or twin) as the grasp env of `lerobot-eval` and the online run:
    `--env.type=uncgrasp_cell --env.robot.type=franka_suction_cell`. Same features and env
    processor as the twin's `uncgrasp_bin`; the robot's grid follows map_height x map_width."""

    robot: RobotConfig = field(default_factory=FrankaSuctionCellConfig)
    task: str | None = "cell"
    fps: int = 1
    max_attempts: int = 25
    map_height: int = 96
    map_width: int = 128
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.robot, SuctionCellConfig):
            raise ValueError(f"env.robot must be a suction-cell robot (franka_suction_cell[_sim]), got {type(self.robot).__name__}")
        robot_maps = (self.robot.map_height, self.robot.map_width)
        if robot_maps[0] is None:  # the robot serves the env's maps (a new config: the given one stays as it is)
            self.robot = dataclasses.replace(self.robot, map_height=self.map_height, map_width=self.map_width)
        elif robot_maps != (self.map_height, self.map_width):
            raise ValueError(
                f"--env.robot.map_height/map_width ({robot_maps[0]}x{robot_maps[1]}) and --env.map_height/map_width "
                f"({self.map_height}x{self.map_width}) disagree: give one of them"
            )
        self.features, self.features_map = map_env_features(self.map_height, self.map_width)

    @property
    def package_name(self) -> str:
        return "lerobot_uncgrasp.envs.configs"

    @property
    def gym_id(self) -> str:
        return cell_gym_id(self.robot.type)

    @property
    def gym_kwargs(self) -> dict:
        return {"robot_config": self.robot, "max_attempts": self.max_attempts, "render_mode": "rgb_array"}

    def get_env_processors(self):
        return map_env_processors()


register_gym_envs()
