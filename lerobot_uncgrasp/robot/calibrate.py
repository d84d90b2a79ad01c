"""Hand-eye calibration (ChArUco board on the flange, fixed D415) and the empty-bin height map
(`uncgrasp-calibrate`: `scripts/uncgrasp_calibrate.py`).

    uncgrasp-calibrate board --out=board.png            # print this, mount it on the flange
    uncgrasp-calibrate hand-eye [--cell=NAME] [--robot_ip=IP]
    uncgrasp-calibrate empty-bin [--cell=NAME] [--robot_ip=IP] [--frames=10]
    uncgrasp-calibrate empty-bin --sim                  # the twin's empty bin (no hardware)

Both write into the cell folder (`robots/<cell>/`), which the real cell and the twin read:
hand-eye updates `cell.json` camera.T_base_camera and adds a "hand_eye" record (date, poses used,
residual); empty-bin writes `empty_bin_height.npy` ((H, W) float32 metres, NaN where no depth was
ever valid) and points `cell.json` "empty_bin_height_map" at it.

Eye-to-hand: the camera is fixed, the board rides on the end effector. For each robot pose i the
arm gives T_base_ee_i and the camera T_cam_board_i; T_base_cam is the X with
T_base_ee_i @ T_ee_board = X @ T_cam_board_i for all i, solved with OpenCV's `calibrateHandEye`
fed the inverted arm poses (its eye-in-hand solver then returns camera -> base).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from lerobot_uncgrasp.cell.spec import CameraSpec, CellSpec
from lerobot_uncgrasp.robot.settings import CharucoSettings, RobotSettings

logger = logging.getLogger(__name__)

EMPTY_BIN_FILE = "empty_bin_height.npy"


def charuco_board(s: CharucoSettings):
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, s.dictionary))
    return cv2.aruco.CharucoBoard((s.squares_x, s.squares_y), s.square_length, s.marker_length, dictionary)


def board_image(s: CharucoSettings, pixels_per_metre: float = 4000.0) -> np.ndarray:
    """The board as a printable grayscale image (print at 100 % so squares are `square_length`)."""
    size = (int(s.squares_x * s.square_length * pixels_per_metre), int(s.squares_y * s.square_length * pixels_per_metre))
    return charuco_board(s).generateImage(size, marginSize=0)


def estimate_board_pose(color: np.ndarray, camera: CameraSpec, board, min_corners: int = 6) -> tuple[np.ndarray, int] | None:
    """T_cam_board (4, 4) from an RGB image, and the number of ChArUco corners used; None if not found."""
    gray = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY) if color.ndim == 3 else color
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(gray)
    if ids is None or len(ids) < min_corners:
        return None
    obj, img = board.matchImagePoints(corners, ids)
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, np.zeros(5), flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.reshape(3)
    return T, len(ids)


@dataclass
class HandEyeResult:
    T_base_camera: np.ndarray  # (4, 4)
    residual_mm: float  # spread of the implied board-on-flange translations over the poses
    residual_deg: float
    num_poses: int


def solve_hand_eye(T_base_ee: list[np.ndarray], T_cam_board: list[np.ndarray], method: int = cv2.CALIB_HAND_EYE_PARK) -> HandEyeResult:
    """Eye-to-hand calibration from paired poses (at least 3, with rotations about different axes)."""
    if len(T_base_ee) != len(T_cam_board) or len(T_base_ee) < 3:
        raise ValueError(f"Hand-eye needs at least 3 paired poses, got {len(T_base_ee)} arm and {len(T_cam_board)} board poses")
    inv = [np.linalg.inv(T) for T in T_base_ee]
    R, t = cv2.calibrateHandEye(
        [T[:3, :3] for T in inv], [T[:3, 3] for T in inv],
        [T[:3, :3] for T in T_cam_board], [T[:3, 3] for T in T_cam_board], method=method,
    )
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, t.reshape(3)
    implied = [np.linalg.inv(Tb) @ X @ Tc for Tb, Tc in zip(T_base_ee, T_cam_board, strict=True)]  # T_ee_board each
    pos = np.array([T[:3, 3] for T in implied])
    R0 = implied[0][:3, :3]
    angles = [np.degrees(np.linalg.norm(cv2.Rodrigues(R0.T @ T[:3, :3])[0])) for T in implied]
    return HandEyeResult(X, float(1000 * np.linalg.norm(pos - pos.mean(0), axis=1).max()), float(max(angles)), len(implied))


def _update_cell_json(cell_directory: Path, update) -> dict:
    path = Path(cell_directory) / "cell.json"
    raw = json.loads(path.read_text())
    update(raw)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(raw, indent=2) + "\n")
    tmp.replace(path)
    return raw


def write_hand_eye(cell_directory: Path, result: HandEyeResult) -> None:
    def update(raw):
        raw["camera"]["T_base_camera"] = np.round(result.T_base_camera, 6).tolist()
        raw["hand_eye"] = {
            "method": "ChArUco, eye-to-hand, OpenCV calibrateHandEye (Park)",
            "date": datetime.now(UTC).isoformat(timespec="seconds"),
            "num_poses": result.num_poses,
            "residual_mm": round(result.residual_mm, 2),
            "residual_deg": round(result.residual_deg, 2),
        }

    _update_cell_json(cell_directory, update)


class HandEyeRobot(Protocol):
    """What hand-eye calibration needs of a connected cell robot (`FrankaSuctionCell` has it)."""

    settings: RobotSettings
    cell: CellSpec

    def move_to_joints(self, q, phase: str = ...) -> None: ...

    def go_to_observe_pose(self) -> None: ...

    def end_effector_pose(self) -> np.ndarray: ...

    def read_camera(self) -> tuple[np.ndarray, np.ndarray]: ...


def calibrate_hand_eye_on_robot(robot: HandEyeRobot, min_poses: int = 4) -> HandEyeResult:
    """Drive a connected cell robot through robot.json's calibration poses, detect the board at
    each, solve, and write the result into the cell folder."""
    s = robot.settings
    if len(s.calibration_joint_poses) < min_poses:
        raise ValueError(f"robot.json lists {len(s.calibration_joint_poses)} calibration_joint_poses, need at least {min_poses}")
    board = charuco_board(s.charuco)
    arm, cam = [], []
    for i, q in enumerate(s.calibration_joint_poses):
        robot.move_to_joints(q, f"calibration pose {i}")
        color, _ = robot.read_camera()
        found = estimate_board_pose(color, robot.cell.camera, board)
        if found is None:
            logger.warning("Calibration pose %d: board not found, skipped", i)
            continue
        arm.append(robot.end_effector_pose())
        cam.append(found[0])
        logger.info("Calibration pose %d: %d corners", i, found[1])
    robot.go_to_observe_pose()
    if len(arm) < min_poses:
        raise RuntimeError(f"The board was seen in {len(arm)} poses, need {min_poses}: check lighting, the board and the poses")
    result = solve_hand_eye(arm, cam)
    write_hand_eye(robot.cell.directory, result)
    logger.info("Hand-eye: residual %.1f mm / %.2f deg over %d poses, written to %s", result.residual_mm, result.residual_deg, result.num_poses, robot.cell.directory)
    return result


def empty_bin_height(maps_list) -> np.ndarray:
    """(H, W) float32 per-cell median height over several TopDownMaps of the empty bin (NaN where never valid)."""
    heights = np.stack([np.where(m.mask, m.height, np.nan) for m in maps_list]).astype(np.float32)
    out = np.full(heights.shape[1:], np.nan, np.float32)
    valid = np.isfinite(heights).any(0)
    out[valid] = np.nanmedian(heights[:, valid], axis=0)
    return out


def write_empty_bin(cell_directory: Path, height: np.ndarray, filename: str = EMPTY_BIN_FILE) -> Path:
    path = Path(cell_directory) / filename
    np.save(path, height.astype(np.float32))
    _update_cell_json(cell_directory, lambda raw: raw.__setitem__("empty_bin_height_map", filename))
    floor = float(np.nanmedian(height)) if np.isfinite(height).any() else float("nan")
    if abs(floor) > 0.005:
        logger.warning("The empty bin's median height is %.1f mm above floor_z: check the hand-eye calibration or floor_z", 1000 * floor)
    return path


def record_empty_bin(robot, frames: int = 10) -> Path:
    """Median of `frames` observations of the (empty) bin from a connected cell robot, written into the cell folder."""
    from lerobot_uncgrasp.robot.observation import observation_to_maps

    maps = [observation_to_maps(robot.get_observation()) for _ in range(frames)]
    return write_empty_bin(robot.cell.directory, empty_bin_height(maps))
