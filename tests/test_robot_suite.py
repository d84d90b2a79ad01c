"""One robot contract, run on both cells: the real driver (against the panda_py / pyrealsense2
STAND-INS of test_robot_real.py) and, for real, the simulation twin. Whatever takes a
`--robot.type` relies on exactly this."""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
from lerobot.robots.utils import make_robot_from_config
from lerobot.utils.errors import DeviceNotConnectedError
from test_robot_real import make_panda_py, make_pyrealsense2

from lerobot_uncgrasp.cell.grasp import GraspRefused
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.constants import ACTION_NAMES, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig, FrankaSuctionCellSimConfig
from lerobot_uncgrasp.robot.observation import observation_to_policy_batch

H, W = 24, 32


@pytest.fixture(params=["real_with_stand_ins", "twin"])
def cell_robot(request, tmp_path, monkeypatch):
    cell = tmp_path / "cell"
    shutil.copytree(load_cell().directory, cell)
    if request.param == "twin":
        cfg = FrankaSuctionCellSimConfig(
            cell=str(cell), map_height=H, map_width=W, num_objects=3, seed=3, camera_width=160, camera_height=120,
            calibration_dir=tmp_path / "calib",
        )
        moved = None
    else:
        log = []
        panda_py, libfranka = make_panda_py(log)
        monkeypatch.setitem(sys.modules, "panda_py", panda_py)
        monkeypatch.setitem(sys.modules, "panda_py.libfranka", libfranka)
        monkeypatch.setitem(sys.modules, "pyrealsense2", make_pyrealsense2())
        cfg = FrankaSuctionCellConfig(cell=str(cell), map_height=H, map_width=W, calibration_dir=tmp_path / "calib")

        def moved():
            return [n for n, _ in log if n.startswith("move") or n in ("vacuum", "drop_off")]

    robot = make_robot_from_config(cfg)
    robot.moves = moved
    yield robot
    if robot.is_connected:
        robot.disconnect()


def snapshot(robot):
    """What a refused action must leave as it was: the arm's motion log, or the twin's objects."""
    if robot.moves is not None:
        return len(robot.moves())
    return [(s.name, s.position.round(6).tolist()) for s in robot.scene.object_states()]


def test_features_are_the_same_on_both_cells(cell_robot):
    assert cell_robot.action_features == dict.fromkeys(ACTION_NAMES, float)
    feats = cell_robot.observation_features
    assert feats[OBS_HEIGHT] == (1, H, W) and feats[OBS_MASK] == (1, H, W)
    with pytest.raises(DeviceNotConnectedError):
        cell_robot.get_observation()
    with pytest.raises(DeviceNotConnectedError):
        cell_robot.send_action(dict.fromkeys(ACTION_NAMES, 0.0))


def test_observation_matches_features_and_feeds_the_policy(cell_robot):
    cell_robot.connect()
    obs = cell_robot.get_observation()
    assert set(obs) == set(cell_robot.observation_features)
    for key, shape in cell_robot.observation_features.items():
        assert obs[key].shape == shape, key
    batch = observation_to_policy_batch(obs)
    assert batch["observation.images.color"].shape == (1, 3, H, W) and batch[OBS_HEIGHT].shape == (1, 1, H, W)
    assert obs[OBS_MASK].mean() > 0.5 and np.all(obs[OBS_HEIGHT] >= -0.01)


@pytest.mark.parametrize(
    "bad", [{"x": 0.95}, {"z": 0.5}, {"alpha": 0.6, "beta": 0.6}, {"x": float("inf")}], ids=["x", "z", "tilt", "inf"]
)
def test_refused_grasp_moves_nothing_on_either_cell(cell_robot, bad):
    cell_robot.connect()
    cell_robot.get_observation()
    before = snapshot(cell_robot)
    action = {"x": 0.5, "y": 0.0, "z": 0.05, "alpha": 0.0, "beta": 0.0, **bad}
    with pytest.raises(GraspRefused):
        cell_robot.send_action(action)
    assert cell_robot.last_outcome.executed is False and cell_robot.last_outcome.reward == 0.0
    assert snapshot(cell_robot) == before


def test_grasp_on_the_highest_point_runs_and_reports_a_binary_reward(cell_robot):
    cell_robot.connect()
    obs = cell_robot.get_observation()
    height = np.where(obs[OBS_MASK][0] > 0, obs[OBS_HEIGHT][0], -1.0)
    row, col = np.unravel_index(np.argmax(height), height.shape)
    x, y = cell_robot.grid.pixel_to_xy(row, col)
    action = np.array([x, y, height[row, col], 0.0, 0.0], np.float32)
    executed = cell_robot.send_action(action)
    assert list(executed) == list(ACTION_NAMES)
    np.testing.assert_allclose([executed[k] for k in ACTION_NAMES], action, atol=1e-6)
    out = cell_robot.last_outcome
    assert out.executed and out.reward in (0.0, 1.0) and out.error is None
    assert out.phases[0] == "pre_grasp" and out.phases[-1] == "observe"


def test_twin_with_the_arm_runs_the_same_contract(tmp_path):
    """The twin's `mode="arm"` (the Panda under robosuite's OSC) behind the same interface."""
    robot = make_robot_from_config(FrankaSuctionCellSimConfig(
        mode="arm", num_objects=2, seed=4, map_height=H, map_width=W, camera_width=160, camera_height=120,
        include_camera_frames=False, calibration_dir=tmp_path / "calib",
    ))
    robot.connect()
    try:
        obs = robot.get_observation()
        assert set(obs) == set(robot.observation_features)
        state = robot.scene.object_states()[0]
        row, col = (int(round(v)) for v in robot.grid.xy_to_pixel(state.com[0], state.com[1]))
        z = float(obs[OBS_HEIGHT][0, row, col])
        executed = robot.send_action({"x": state.com[0], "y": state.com[1], "z": z, "alpha": 0.0, "beta": 0.0})
        assert executed["z"] == pytest.approx(z) and robot.last_outcome.executed and robot.last_outcome.reward in (0.0, 1.0)
        with pytest.raises(GraspRefused):
            robot.send_action({"x": 0.5, "y": 0.0, "z": 0.6, "alpha": 0.0, "beta": 0.0})
    finally:
        robot.disconnect()
