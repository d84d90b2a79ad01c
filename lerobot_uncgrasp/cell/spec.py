"""The cell described as data: load `robots/<name>/cell.json` (workspace, bin, camera, cup).

The twin and the real robot read the same file, so a calibration written there moves both.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.resources import data_dir

ROBOTS_DIR = data_dir("robots")
DEFAULT_CELL = "franka_suction_cell"


@dataclass(frozen=True)
class CameraSpec:
    """Pinhole intrinsics (pixels) and the camera pose in the base frame (OpenCV axes: z forward)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    T_base_camera: np.ndarray  # (4, 4)
    depth_min: float = 0.3
    depth_max: float = 1.5

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CellSpec:
    name: str
    grid: WorkspaceGrid
    camera: CameraSpec
    bin_center: tuple[float, float, float]
    bin_inner_size: tuple[float, float]
    bin_wall_height: float
    grasp_z_limits: tuple[float, float]
    max_tilt: float
    cup_diameter: float
    cup_bellows_length: float
    vacuum_pressure_kpa: float
    place_pose: tuple[float, ...]
    lift_height: float
    hold_time_s: float
    raw: dict = field(repr=False, default_factory=dict)
    directory: Path | None = None

    @property
    def empty_bin_height_path(self) -> Path | None:
        rel = self.raw.get("empty_bin_height_map")
        return None if rel is None or self.directory is None else self.directory / rel


def cell_dir(name: str = DEFAULT_CELL) -> Path:
    return ROBOTS_DIR / name


def load_cell(name_or_path: str | Path = DEFAULT_CELL) -> CellSpec:
    """Load a cell by name (a folder of `robots/`) or by the path of its folder or JSON file."""
    path = Path(name_or_path)
    if not path.exists():
        path = cell_dir(str(name_or_path))
    if path.is_dir():
        path = path / "cell.json"
    if not path.is_file():
        raise FileNotFoundError(f"No cell description at {path} (known cells: {sorted(p.name for p in ROBOTS_DIR.iterdir())})")
    raw = json.loads(path.read_text())
    cam = raw["camera"]
    T = np.asarray(cam["T_base_camera"], dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{path}: camera.T_base_camera must be 4x4, got {T.shape}")
    cup = raw["suction_cup"]
    return CellSpec(
        name=raw["name"],
        grid=WorkspaceGrid(**raw["workspace"]),
        camera=CameraSpec(
            width=cam["width"], height=cam["height"], fx=cam["fx"], fy=cam["fy"], cx=cam["cx"], cy=cam["cy"],
            T_base_camera=T, depth_min=cam.get("depth_min", 0.3), depth_max=cam.get("depth_max", 1.5),
        ),
        bin_center=tuple(raw["bin"]["center"]),
        bin_inner_size=tuple(raw["bin"]["inner_size"]),
        bin_wall_height=raw["bin"]["wall_height"],
        grasp_z_limits=tuple(raw["grasp_z_limits"]),
        max_tilt=raw["max_tilt"],
        cup_diameter=cup["diameter"],
        cup_bellows_length=cup["bellows_length"],
        vacuum_pressure_kpa=cup["vacuum_pressure_kpa"],
        place_pose=tuple(raw["place_pose"]),
        lift_height=raw["lift_height"],
        hold_time_s=raw["hold_time_s"],
        raw=raw,
        directory=path.parent,
    )
