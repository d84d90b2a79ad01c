"""The real cell's hardware settings as data: `robots/<cell>/robot.json` (IP, camera, speeds, vacuum, timeouts).

Geometry (workspace, bin, camera intrinsics and hand-eye calibration, place pose) lives in
`cell.json` and is read through `lerobot_uncgrasp.cell.load_cell`; this file holds what only the
real hardware needs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from lerobot_uncgrasp.cell.spec import cell_dir

DEFAULT_SETTINGS_FILE = "robot.json"


@dataclass(frozen=True)
class CameraSettings:
    serial_number_or_name: str = "Intel RealSense D415"
    width: int = 640
    height: int = 480
    fps: int = 30
    warmup_s: int = 1
    frame_timeout_s: float = 2.0


@dataclass(frozen=True)
class CharucoSettings:
    squares_x: int = 5
    squares_y: int = 7
    square_length: float = 0.03  # metres
    marker_length: float = 0.022  # metres
    dictionary: str = "DICT_5X5_100"
    T_ee_board_guess: list | None = None


@dataclass(frozen=True)
class RobotSettings:
    """Hardware settings of the real cell. Speeds are panda-py speed factors in (0, 1], which scale
    its velocity and acceleration limits together; times are seconds; lengths metres."""

    name: str = "franka_suction_cell"
    robot_ip: str = "172.16.0.2"
    camera: CameraSettings = field(default_factory=CameraSettings)
    observe_joints: tuple[float, ...] = (1.2, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
    approach_offset: float = 0.08  # pre-grasp distance back along the approach direction
    contact_push: float = 0.01  # how far past the surface the cup is pressed (compresses the bellows)
    speed_factor_transit: float = 0.2
    speed_factor_approach: float = 0.05
    vacuum_level: int = 100  # libfranka VacuumGripper.vacuum() setpoint, 0..255 (x 10 mbar)
    vacuum_timeout_s: float = 1.0
    drop_off_timeout_s: float = 1.0
    # The pump's production-setup profile (P0..P3) holds its H1/H2 vacuum thresholds, which decide part_present.
    vacuum_profile: str = "kP0"
    success_requires_control_range: bool = True  # success = part_present (and in_control_range)
    min_vacuum_mbar: float = 0.0  # and, when > 0, at least this vacuum after transport
    motion_timeout_s: float = 20.0  # watchdog on every blocking arm call
    gripper_timeout_s: float = 5.0  # watchdog on every blocking pump call
    recover_attempts: int = 2
    clear_height: float = 0.01  # the bin counts as clear when nothing stands this far above the empty-bin map
    clear_min_area: float = 0.0004  # ... over more than this area [m^2] (2 x 2 cm)
    joint_limit_margin: float = 0.05  # radians kept clear of every joint limit
    tool_yaw_candidates: tuple[float, ...] = (0.0, 1.5708, -1.5708, 3.1416)  # cup turns tried about its axis
    joint_limits_lower: tuple[float, ...] = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
    joint_limits_upper: tuple[float, ...] = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
    calibration_joint_poses: tuple[tuple[float, ...], ...] = ()
    charuco: CharucoSettings = field(default_factory=CharucoSettings)
    comment: str = ""

    def __post_init__(self):
        for name in ("speed_factor_transit", "speed_factor_approach"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f"robot settings: {name} must be in (0, 1], got {v}")
        for name in ("vacuum_timeout_s", "drop_off_timeout_s", "motion_timeout_s", "gripper_timeout_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"robot settings: {name} must be positive, got {getattr(self, name)}")
        if self.vacuum_profile not in ("kP0", "kP1", "kP2", "kP3"):
            raise ValueError(f"robot settings: vacuum_profile must be kP0..kP3, got {self.vacuum_profile!r}")
        if not 0 <= self.vacuum_level <= 255:
            raise ValueError(f"robot settings: vacuum_level must be in 0..255, got {self.vacuum_level}")
        if len(self.observe_joints) != 7 or len(self.joint_limits_lower) != 7 or len(self.joint_limits_upper) != 7:
            raise ValueError("robot settings: observe_joints and joint limits need 7 values each")
        if not self.tool_yaw_candidates:
            raise ValueError("robot settings: tool_yaw_candidates needs at least one yaw")
        if np.any(np.asarray(self.joint_limits_lower) >= np.asarray(self.joint_limits_upper)):
            raise ValueError("robot settings: every lower joint limit must be below its upper limit")


def _build(cls, raw: dict, where: str):
    known = {f.name for f in fields(cls)}
    unknown = set(raw) - known
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {sorted(unknown)}; known: {sorted(known)}")
    return cls(**raw)


def load_robot_settings(cell: str | Path = "franka_suction_cell", filename: str = DEFAULT_SETTINGS_FILE) -> RobotSettings:
    """Read `robot.json` from a cell folder (a name under `robots/`, or a path to a folder or a JSON file)."""
    path = Path(cell)
    if not path.exists():
        path = cell_dir(str(cell))
    if path.is_dir():
        path = path / filename
    if not path.is_file():
        raise FileNotFoundError(f"No robot settings at {path}")
    raw = json.loads(path.read_text())
    raw = dict(raw)
    if "camera" in raw:
        raw["camera"] = _build(CameraSettings, raw["camera"], f"{path}: camera")
    if "charuco" in raw:
        raw["charuco"] = _build(CharucoSettings, raw["charuco"], f"{path}: charuco")
    for key in ("observe_joints", "joint_limits_lower", "joint_limits_upper", "tool_yaw_candidates"):
        if key in raw:
            raw[key] = tuple(float(v) for v in raw[key])
    if "calibration_joint_poses" in raw:
        raw["calibration_joint_poses"] = tuple(tuple(float(v) for v in q) for q in raw["calibration_joint_poses"])
    return _build(RobotSettings, raw, str(path))
