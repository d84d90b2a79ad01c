"""`uncgrasp-calibrate`: the hand-eye solve, ChArUco detection on rendered images, the whole
calibration on the real driver (panda_py / pyrealsense2 STAND-INS; the stand-in camera renders the
board where the stand-in arm holds it), and the empty-bin height map."""

from __future__ import annotations

import json
import shutil
import sys

import cv2
import numpy as np
import pytest
from test_robot_real import make_panda_py, make_pyrealsense2

from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.robot.calibrate import (
    board_image,
    calibrate_hand_eye_on_robot,
    charuco_board,
    estimate_board_pose,
    record_empty_bin,
    solve_hand_eye,
)
from lerobot_uncgrasp.robot.settings import CharucoSettings

CELL = load_cell()
PPM = 4000.0  # board image pixels per metre
BOARD = CharucoSettings()  # robot.json's board


def rot(axis, angle):
    return cv2.Rodrigues(np.asarray(axis, float) / np.linalg.norm(axis) * angle)[0]


def pose(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def render_board(T_cam_board, camera, s=BOARD):
    """The board as the camera sees it: its printed image mapped through the plane homography."""
    img = board_image(s, PPM)
    Rt = T_cam_board[:3, [0, 1, 3]]
    H = camera.K @ Rt @ np.diag([1 / PPM, 1 / PPM, 1.0])
    gray = cv2.warpPerspective(img, H, (camera.width, camera.height), flags=cv2.INTER_LINEAR, borderValue=255)
    return np.repeat(gray[..., None], 3, axis=2)


def board_facing_camera(i):
    """Board poses in the base frame: about 0.35 m under the camera, tilted up to ~20 degrees."""
    rng = np.random.default_rng(i)
    R = rot([1, 0, 0], np.pi) @ rot(rng.normal(size=3), np.radians(rng.uniform(8, 20)))  # face up towards the camera
    t = np.array([0.425, 0.105, 0.35]) + rng.uniform(-0.03, 0.03, 3)  # board centre under the camera
    return pose(R, t)


T_EE_BOARD = pose(rot([0, 0, 1], 0.3), [0.02, -0.01, 0.05])


def test_hand_eye_solve_recovers_the_camera_pose():
    X = CELL.camera.T_base_camera @ pose(rot([0.3, -0.2, 1], 0.05), [0.01, -0.02, 0.015])
    rng = np.random.default_rng(0)
    arm, cam = [], []
    for i in range(8):
        T_base_board = board_facing_camera(i)
        T_base_ee = T_base_board @ np.linalg.inv(T_EE_BOARD)
        noise = pose(rot(rng.normal(size=3), np.radians(0.05)), rng.normal(scale=0.0003, size=3))
        arm.append(T_base_ee)
        cam.append(np.linalg.inv(X) @ T_base_board @ noise)
    r = solve_hand_eye(arm, cam)
    assert np.abs(r.T_base_camera[:3, 3] - X[:3, 3]).max() < 0.003
    assert np.degrees(np.linalg.norm(cv2.Rodrigues(r.T_base_camera[:3, :3].T @ X[:3, :3])[0])) < 0.3
    assert r.residual_mm < 3.0 and r.num_poses == 8
    with pytest.raises(ValueError, match="at least 3"):
        solve_hand_eye(arm[:2], cam[:2])


def test_charuco_pose_from_a_rendered_image():
    T_cam_board = np.linalg.inv(CELL.camera.T_base_camera) @ board_facing_camera(3)
    found = estimate_board_pose(render_board(T_cam_board, CELL.camera), CELL.camera, charuco_board(CharucoSettings()))
    assert found is not None and found[1] >= 15
    T, _ = found
    assert np.abs(T[:3, 3] - T_cam_board[:3, 3]).max() < 0.004
    assert np.degrees(np.linalg.norm(cv2.Rodrigues(T[:3, :3].T @ T_cam_board[:3, :3])[0])) < 1.0
    assert estimate_board_pose(np.full((480, 640, 3), 255, np.uint8), CELL.camera, charuco_board(CharucoSettings())) is None


@pytest.fixture
def real_robot(tmp_path, monkeypatch):
    cell = tmp_path / "cell"
    shutil.copytree(CELL.directory, cell)
    panda_py, libfranka = make_panda_py([])
    monkeypatch.setitem(sys.modules, "panda_py", panda_py)
    monkeypatch.setitem(sys.modules, "panda_py.libfranka", libfranka)
    monkeypatch.setitem(sys.modules, "pyrealsense2", make_pyrealsense2(box_height=0.0))
    from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig
    from lerobot_uncgrasp.robot.franka_suction_cell import FrankaSuctionCell

    robot = FrankaSuctionCell(FrankaSuctionCellConfig(cell=str(cell), map_height=24, map_width=32, calibration_dir=tmp_path / "c"))
    robot.connect()
    robot.stand_in_arm = panda_py.arms[-1]
    yield robot
    robot.disconnect()


def test_hand_eye_on_the_robot_writes_the_calibration_into_cell_json(real_robot):
    robot, arm = real_robot, real_robot.stand_in_arm
    X_true = CELL.camera.T_base_camera @ pose(rot([1, 1, 0], 0.03), [0.012, 0.008, -0.01])
    poses = [np.asarray(q) for q in robot.settings.calibration_joint_poses]

    def stand_in_fk_move(positions, speed_factor=0.2, **kw):  # the stand-in arm's "kinematics": pose i for joint set i
        arm.q = np.asarray(positions, float)
        hits = [i for i, q in enumerate(poses) if np.allclose(q, positions)]
        if hits:
            arm.pose = board_facing_camera(hits[0]) @ np.linalg.inv(T_EE_BOARD)
        return True

    arm.move_to_joint_position = stand_in_fk_move

    class BoardCamera:  # stand-in D415 image: the board where the arm holds it, seen from the true camera pose
        is_connected = True

        def read(self):
            T_cam_board = np.linalg.inv(X_true) @ arm.pose @ T_EE_BOARD
            return render_board(T_cam_board, CELL.camera), np.zeros((480, 640), np.float32)

        def disconnect(self):
            pass

    robot.camera = BoardCamera()
    assert not robot.is_calibrated
    r = calibrate_hand_eye_on_robot(robot)
    raw = json.loads((robot.cell.directory / "cell.json").read_text())
    T = np.asarray(raw["camera"]["T_base_camera"])
    assert np.abs(T[:3, 3] - X_true[:3, 3]).max() < 0.005 and r.residual_mm < 5
    assert raw["hand_eye"]["num_poses"] == len(poses) and raw["workspace"] == CELL.raw["workspace"]
    assert load_cell(robot.cell.directory).raw["hand_eye"]["residual_mm"] == pytest.approx(r.residual_mm, abs=0.01)
    np.testing.assert_allclose(arm.q, robot.settings.observe_joints)  # back out of the camera's view


def test_empty_bin_height_map_is_written_and_referenced(real_robot):
    path = record_empty_bin(real_robot, frames=3)
    h = np.load(path)
    assert h.shape == (24, 32) and np.nanmax(np.abs(h)) < 0.002 and np.isfinite(h).mean() > 0.9
    assert load_cell(real_robot.cell.directory).empty_bin_height_path == path
    # With the map, the real cell can tell a clear bin (the paper's episode end) from one with objects.
    real_robot.cell = load_cell(real_robot.cell.directory)
    obs = real_robot.get_observation()
    assert real_robot.bin_clear(obs) is True
    obs["observation.height"][0, 10:14, 10:14] += 0.03  # a 12 x 12 mm, 3 cm high object
    assert real_robot.bin_clear(obs) is False


def test_board_cli_writes_a_printable_board(tmp_path):
    from test_cli import exit_code

    from lerobot_uncgrasp.scripts.uncgrasp_calibrate import main

    out = tmp_path / "board.png"
    assert exit_code(main, ["board", "--out", str(out)]) == 0
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (int(7 * 0.03 * PPM), int(5 * 0.03 * PPM))
