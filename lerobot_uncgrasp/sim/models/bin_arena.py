"""The cell's arena: floor, a stand (its top is the robot base plane) and the tray, with the D415."""

from __future__ import annotations

import math

import numpy as np
from robosuite.models.arenas import Arena
from robosuite.utils.mjcf_utils import array_to_string, find_elements

from lerobot_uncgrasp.cell.spec import CameraSpec, CellSpec, cell_dir
from lerobot_uncgrasp.sim.frames import BaseFrame

BIN_ARENA_XML = cell_dir() / "assets" / "bin_arena.xml"
CAMERA_NAME = "d415"

# OpenCV camera axes (x right, y down, z forward) -> MuJoCo camera axes (x right, y up, looking along -z).
_CV_TO_MJ = np.diag([1.0, -1.0, -1.0])


def mujoco_camera_pose(camera: CameraSpec, frame: BaseFrame) -> tuple[np.ndarray, np.ndarray, float]:
    """World position, MuJoCo `xyaxes` (6,) and `fovy` (degrees) of a pinhole camera.

    MuJoCo renders with the principal point at the image centre and square pixels, so the
    intrinsics must satisfy fx == fy and (cx, cy) at the centre (within a pixel).
    """
    if not math.isclose(camera.fx, camera.fy, rel_tol=1e-3):
        raise ValueError(f"The simulated camera needs square pixels, got fx={camera.fx} fy={camera.fy}")
    if abs(camera.cx - (camera.width / 2 - 0.5)) > 1.0 or abs(camera.cy - (camera.height / 2 - 0.5)) > 1.0:
        raise ValueError(
            f"The simulated camera needs a centred principal point, got ({camera.cx}, {camera.cy}) for {camera.width}x{camera.height}"
        )
    R = camera.T_base_camera[:3, :3] @ _CV_TO_MJ
    pos = frame.to_world(camera.T_base_camera[:3, 3])
    fovy = math.degrees(2.0 * math.atan(0.5 * camera.height / camera.fy))
    return pos, np.concatenate([R[:, 0], R[:, 1]]), fovy


class BinArena(Arena):
    """The tray of `cell` (inner size, wall height and thickness) on a stand, and the calibrated camera."""

    def __init__(self, cell: CellSpec, camera: CameraSpec | None = None, frame: BaseFrame | None = None):
        super().__init__(str(BIN_ARENA_XML))
        self.cell = cell
        self.frame = frame or BaseFrame()
        camera = camera or cell.camera
        lx, ly = (s / 2 for s in cell.bin_inner_size)
        h = cell.bin_wall_height / 2
        t = cell.raw.get("bin", {}).get("wall_thickness", 0.01) / 2
        base_z = self.frame.origin_in_world[2]
        tray = find_elements(self.worldbody, "body", {"name": "tray"}, return_first=True)
        tray.set("pos", array_to_string(self.frame.to_world(cell.bin_center)))
        layout = {
            # A thick floor: fast-falling objects must not tunnel through it.
            "tray_floor": ([0, 0, -0.025], [lx + 2 * t, ly + 2 * t, 0.025]),
            "tray_wall_px": ([lx + t, 0, h], [t, ly + 2 * t, h]),
            "tray_wall_nx": ([-lx - t, 0, h], [t, ly + 2 * t, h]),
            "tray_wall_py": ([0, ly + t, h], [lx + 2 * t, t, h]),
            "tray_wall_ny": ([0, -ly - t, h], [lx + 2 * t, t, h]),
        }
        for name, (pos, size) in layout.items():
            for suffix in ("_col", "_vis"):
                geom = find_elements(self.worldbody, "geom", {"name": name + suffix}, return_first=True)
                geom.set("pos", array_to_string(pos))
                geom.set("size", array_to_string(size))
        # The stand reaches from the floor to just under the tray (and under the robot base at the origin).
        x_lo, x_hi = min(-0.25, cell.bin_center[0] - lx - 0.4), cell.bin_center[0] + lx + 0.4
        cx, half_x = (x_lo + x_hi) / 2, (x_hi - x_lo) / 2
        stand_size = [half_x, ly + 0.4, (base_z - 0.05) / 2]
        for suffix in ("_col", "_vis"):
            geom = find_elements(self.worldbody, "geom", {"name": "stand" + suffix}, return_first=True)
            geom.set("pos", array_to_string([cx, 0, (base_z - 0.05) / 2]))
            geom.set("size", array_to_string(stand_size))
        pos, xyaxes, fovy = mujoco_camera_pose(camera, self.frame)
        cam = find_elements(self.worldbody, "camera", {"name": CAMERA_NAME}, return_first=True)
        cam.set("pos", array_to_string(pos))
        cam.set("xyaxes", array_to_string(xyaxes))
        cam.set("fovy", f"{fovy:.6f}")
