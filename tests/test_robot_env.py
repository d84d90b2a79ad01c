"""`uncgrasp_cell`: a cell robot as the grasp env of the online run and `lerobot-eval`, on the twin
for real and on the real driver with the panda_py / pyrealsense2 STAND-INS of test_robot_real.py."""

from __future__ import annotations

import shutil
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
from test_robot_real import StandInPumpState, make_panda_py, make_pyrealsense2

from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.envs.configs import GRASP_METRICS, UncGraspCellEnvConfig
from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig, FrankaSuctionCellSimConfig

H, W = 24, 32
INFO_KEYS = {"is_success", "grasp_success", "objects_total", "objects_remaining", "refused", "refusal_reason", "attempts"}


@pytest.fixture
def cell(tmp_path):
    d = tmp_path / "cell"
    shutil.copytree(load_cell().directory, d)
    return d


def highest_point(obs, grid):
    height, mask = obs["height"][0], obs["valid_mask"][0]
    row, col = np.unravel_index(np.argmax(np.where(mask > 0, height, -1)), (H, W))
    x, y = grid.pixel_to_xy(row, col)
    return np.array([x, y, height[row, col], 0.0, 0.0], np.float32)


def test_twin_through_the_robot_interface_keeps_the_env_contract(cell, tmp_path):
    from lerobot.envs.factory import make_env
    from lerobot.envs.utils import prepare_canonical_observation

    robot = FrankaSuctionCellSimConfig(cell=str(cell), num_objects=2, camera_width=160, camera_height=120, calibration_dir=tmp_path / "c")
    cfg = UncGraspCellEnvConfig(robot=robot, map_height=H, map_width=W, max_attempts=2)
    vec = make_env(cfg, n_envs=1)[cfg.task][0]  # what lerobot-eval builds: {task: {task id: vector env}}
    obs, info = vec.reset(seed=[7])
    assert vec.metadata.get("canonical_observations")  # LeRobot serves the env's maps in the policy's keys
    assert obs[OBS_COLOR].shape == (1, H, W, 3) and obs[OBS_HEIGHT].shape == (1, 1, H, W)
    batch = cfg.get_env_processors()[0](prepare_canonical_observation(obs))
    assert batch[OBS_MASK].shape == (1, 1, H, W) and batch[OBS_COLOR].shape == (1, 3, H, W)
    assert set(torch.unique(batch[OBS_MASK]).tolist()) <= {0.0, 1.0}
    assert (batch[OBS_HEIGHT] * batch[OBS_MASK]).max() > 0.0  # two objects lie in the bin
    grid = load_cell(str(cell)).grid.resized(H, W)
    action = highest_point({"height": obs[OBS_HEIGHT][0], "valid_mask": obs[OBS_MASK][0]}, grid)
    obs, reward, terminated, truncated, info = vec.step(action[None])
    metrics = info["metrics"]  # what LeRobot's vector env passes on of the env's info
    assert reward[0] in (0.0, 1.0) and set(GRASP_METRICS) <= set(metrics)
    assert metrics["attempts"][0] == 1 and metrics["objects_remaining"][0] == 2 - int(reward[0])
    assert metrics["grasp_success"][0] == reward[0]
    vec.close()


def test_refused_grasp_is_a_zero_reward_step_that_moves_nothing(cell, tmp_path):
    import lerobot_uncgrasp.envs.configs  # noqa: F401  (registers the gym ids)

    robot = FrankaSuctionCellSimConfig(cell=str(cell), num_objects=2, camera_width=160, camera_height=120, calibration_dir=tmp_path / "c")
    cfg = UncGraspCellEnvConfig(robot=robot, map_height=H, map_width=W)
    env = gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)
    env.reset(seed=1)
    before = [s.position.round(6).tolist() for s in env.unwrapped.robot.scene.object_states()]
    _, reward, terminated, truncated, info = env.step(np.array([0.9, 0.0, 0.05, 0.0, 0.0], np.float32))
    assert reward == 0.0 and info["refused"] and "workspace" in info["refusal_reason"] and not terminated
    assert [s.position.round(6).tolist() for s in env.unwrapped.robot.scene.object_states()] == before
    env.close()


def test_real_cell_env_asks_for_a_refill_when_the_bin_is_clear(cell, tmp_path, monkeypatch):
    from lerobot_uncgrasp.robot.calibrate import write_empty_bin
    from lerobot_uncgrasp.robot.env import CellRobotEnv

    panda_py, libfranka = make_panda_py([])
    monkeypatch.setitem(sys.modules, "panda_py", panda_py)
    monkeypatch.setitem(sys.modules, "panda_py.libfranka", libfranka)
    monkeypatch.setitem(sys.modules, "pyrealsense2", make_pyrealsense2())  # a floor and one 5 cm box
    write_empty_bin(cell, np.zeros((H, W), np.float32))
    prompts = []
    cfg = UncGraspCellEnvConfig(robot=FrankaSuctionCellConfig(cell=str(cell), calibration_dir=tmp_path / "c"), map_height=H, map_width=W)
    env = CellRobotEnv(robot_config=cfg.robot, keys=prompts.append)
    obs, info = env.reset()
    assert prompts == [] and info["objects_remaining"] == -1  # the box is there: no refill
    held = StandInPumpState(part_present=True, in_control_range=True)
    panda_py.pumps[-1].states = [held, held]
    obs, reward, terminated, truncated, info = env.step(highest_point(obs, env.robot.grid))
    assert reward == 1.0 and info["grasp_success"] and not terminated  # the stand-in camera still sees the box
    env.robot.bin_clear = lambda obs: True  # as if the box were gone
    _, _, terminated, _, info = env.step(highest_point(obs, env.robot.grid))
    assert terminated and info["is_success"]
    env.reset()
    assert prompts == ["The bin is clear: refill it, then press Enter:"]
    env.close()


def test_lerobot_eval_runs_a_policy_on_the_cell_robot_interface(cell, tmp_path):
    import json
    import os
    import subprocess
    from pathlib import Path

    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    cfg = UncGraspConfig(map_height=H, map_width=W, device="cpu", trunk_channels=[8, 8], trunk_blocks=1, head_hidden=8)
    ckpt = tmp_path / "policy"
    pre, post = make_uncgrasp_pre_post_processors(cfg)
    UncGraspPolicy(cfg).save_pretrained(ckpt)
    pre.save_pretrained(ckpt)
    post.save_pretrained(ckpt)
    cmd = [
        str(Path(sys.executable).with_name("lerobot-eval")), f"--policy.path={ckpt}", "--policy.device=cpu",
        "--env.type=uncgrasp_cell", "--env.robot.type=franka_suction_cell_sim", f"--env.robot.cell={cell}",
        "--env.robot.num_objects=2", "--env.robot.camera_width=160", "--env.robot.camera_height=120",
        f"--env.robot.calibration_dir={tmp_path / 'calib'}", f"--env.map_height={H}", f"--env.map_width={W}",
        "--env.max_attempts=2", "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={tmp_path / 'eval'}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env={**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl"})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert info["per_group"]["cell"]["n_episodes"] == 1 and "pc_success" in info["per_group"]["cell"]
