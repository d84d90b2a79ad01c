"""LeRobot `RobotConfig`s of the suction cell: `franka_suction_cell` (real) and `franka_suction_cell_sim` (twin),
(the `EnvConfig` `uncgrasp_cell` that runs either as a grasp env is in `lerobot_uncgrasp.envs.configs`).

Both describe the same cell (`robots/<cell>/cell.json`) and expose the same observation and action
features, so any command that takes `--robot.type=...` runs on either. LeRobot's
`make_robot_from_config` finds the robot classes by name (config class name minus `Config`) in
`lerobot_uncgrasp.robot`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.cameras import CameraConfig
from lerobot.cameras.realsense import RealSenseCameraConfig
from lerobot.robots.config import RobotConfig

from lerobot_uncgrasp.cell.spec import DEFAULT_CELL

CAMERA_NAME = "d415"


@dataclass(kw_only=True)
class SuctionCellConfig(RobotConfig):
    """What the real cell and its twin share."""

    # The cell: a folder name under robots/ or a path to a cell folder or its cell.json.
    cell: str = DEFAULT_CELL
    # Grid of the top-down maps; None keeps the cell's (96 x 128). Must keep square cells.
    map_height: int | None = None
    map_width: int | None = None
    # Also return the raw camera color and depth frames in every observation.
    include_camera_frames: bool = True

    def __post_init__(self):
        if (self.map_height is None) != (self.map_width is None):
            raise ValueError("Set both map_height and map_width, or neither")
        for name in ("map_height", "map_width", "camera_width", "camera_height"):
            value = getattr(self, name, None)
            if value is not None and value < 1:  # 0 would silently mean "the cell's default"
                raise ValueError(f"{name} must be a positive size or None (the cell's), got {value}")
        super().__post_init__()


@RobotConfig.register_subclass("franka_suction_cell")
@dataclass(kw_only=True)
class FrankaSuctionCellConfig(SuctionCellConfig):
    """The real cell: Franka arm (panda-python), Schmalz cobot pump (libfranka VacuumGripper), D415."""

    # Robot IP; None reads it from robots/<cell>/robot.json.
    robot_ip: str | None = None
    # Hardware settings file in the cell folder (speeds, vacuum, timeouts, observe pose).
    settings_file: str = "robot.json"
    # The D415 with depth on; empty builds it from robot.json's "camera" entry.
    cameras: dict[str, CameraConfig] = field(default_factory=dict)

    def __post_init__(self):
        if not self.cameras:
            from lerobot_uncgrasp.cell.spec import load_cell
            from lerobot_uncgrasp.robot.settings import load_robot_settings

            cam = load_robot_settings(load_cell(self.cell).directory, self.settings_file).camera
            self.cameras = {
                CAMERA_NAME: RealSenseCameraConfig(
                    serial_number_or_name=cam.serial_number_or_name,
                    fps=cam.fps,
                    width=cam.width,
                    height=cam.height,
                    use_depth=True,
                    warmup_s=cam.warmup_s,
                )
            }
        if len(self.cameras) != 1 or not isinstance(next(iter(self.cameras.values())), RealSenseCameraConfig):
            raise ValueError(f"The cell takes exactly one RealSense camera, got {self.cameras}")
        if not next(iter(self.cameras.values())).use_depth:
            raise ValueError("The cell camera needs depth: set use_depth=true")
        super().__post_init__()


@RobotConfig.register_subclass("franka_suction_cell_sim")
@dataclass(kw_only=True)
class FrankaSuctionCellSimConfig(SuctionCellConfig):
    """The robosuite/MuJoCo twin of the cell behind the same Robot interface."""

    # Objects dropped into the bin at every reset (the paper: 10-17 online, 17 for evaluation).
    num_objects: int = 10
    # Seed of the first bin; each refill uses the next seed. None draws one.
    seed: int | None = 0
    # Refill the bin by itself when it is empty (a real operator would tip the place bin back).
    auto_refill: bool = True
    # "floating": the cup alone on a mocap body (fast); "arm": the Panda driven by robosuite's OSC.
    mode: str = "floating"
    # Object set of the twin (see lerobot_uncgrasp.sim.models.objects).
    object_set: str = "regular"
    # Rendered camera resolution; None keeps the D415's (640 x 480). Intrinsics scale with it.
    camera_width: int | None = None
    camera_height: int | None = None
