"""The twin as a gymnasium env and as LeRobot's env "uncgrasp_bin" (lerobot-eval end to end)."""

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import lerobot_uncgrasp.envs.configs  # noqa: F401  (registers the gym ids)
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.sim import oracle_action

H, W = 24, 32
TINY = dict(map_height=H, map_width=W, camera_width=160, camera_height=120)


@pytest.fixture
def env():
    e = gym.make("uncgrasp_bin/regular", num_objects=3, max_attempts=4, **TINY)
    yield e
    e.close()


def test_check_env(env):
    check_env(env.unwrapped)


def test_observation_and_info_contract(env):
    obs, info = env.reset(seed=0)
    assert obs["pixels"]["color"].shape == (H, W, 3) and obs["pixels"]["color"].dtype == np.uint8
    assert obs["height"].shape == obs["valid_mask"].shape == (1, H, W) and obs["height"].dtype == np.float32
    u = env.unwrapped
    color, depth = u.last_frame
    assert color.shape == (120, 160, 3) and depth.shape == (120, 160)
    np.testing.assert_array_equal(u.last_maps.height, obs["height"][0])
    np.testing.assert_array_equal(u.last_maps.mask, obs["valid_mask"][0] > 0)
    assert info["objects_total"] == info["objects_remaining"] == 3
    assert info["is_success"] is False and info["refused"] is False


def test_oracle_clears_and_terminates(env):
    env.reset(seed=1)
    rewards, terminated, truncated, info = [], False, False, {}
    while not (terminated or truncated):
        _, r, terminated, truncated, info = env.step(oracle_action(env.unwrapped.scene))
        rewards.append(r)
    assert sum(rewards) == info["objects_total"] - info["objects_remaining"]
    if terminated:
        assert info["is_success"] and info["objects_remaining"] == 0
    else:
        assert len(rewards) == 4


def test_refused_actions_and_truncation(env):
    env.reset(seed=2)
    before = env.unwrapped.scene.data.qpos.copy()
    for k in range(4):
        _, r, terminated, truncated, info = env.step(np.array([np.nan] * 5, dtype=np.float32))
        assert r == 0.0 and info["refused"] and "finite" in info["refusal_reason"]
        assert not terminated and truncated == (k == 3)
    np.testing.assert_array_equal(env.unwrapped.scene.data.qpos, before)


def test_same_seed_same_observation(env):
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    np.testing.assert_array_equal(a["height"], b["height"])
    np.testing.assert_array_equal(a["pixels"]["color"], b["pixels"]["color"])


def test_env_config_and_processor():
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.utils import prepare_canonical_observation

    cfg = EnvConfig.get_choice_class("uncgrasp_bin")(task="hard", num_objects=2, map_height=H, map_width=W,
                                                       camera_width=160, camera_height=120, max_attempts=2)
    assert cfg.gym_id == "uncgrasp_bin/hard"
    from lerobot.envs.factory import make_env

    vec = make_env(cfg, n_envs=1)["hard"][0]  # {task: {task id: vector env}}
    obs, _ = vec.reset(seed=[0])
    pre, _ = cfg.get_env_processors()
    batch = pre(prepare_canonical_observation(obs))
    assert batch[OBS_COLOR].shape == (1, 3, H, W)
    assert batch[OBS_HEIGHT].shape == (1, 1, H, W) and batch[OBS_MASK].shape == (1, 1, H, W)
    assert set(torch.unique(batch[OBS_MASK]).tolist()) <= {0.0, 1.0}
    vec.close()
    with pytest.raises(ValueError, match="task"):
        EnvConfig.get_choice_class("uncgrasp_bin")(task="shiny")


def test_lerobot_eval_one_short_episode(tmp_path):
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    cfg = UncGraspConfig(map_height=H, map_width=W, device="cpu", trunk_channels=[8, 8], trunk_blocks=1, head_hidden=8)
    policy = UncGraspPolicy(cfg)
    pre, post = make_uncgrasp_pre_post_processors(cfg)
    ckpt = tmp_path / "tiny_policy"
    policy.save_pretrained(ckpt)
    pre.save_pretrained(ckpt)
    post.save_pretrained(ckpt)
    out = tmp_path / "eval"
    cmd = [
        str(Path(sys.executable).with_name("lerobot-eval")), f"--policy.path={ckpt}", "--policy.device=cpu",
        "--env.type=uncgrasp_bin", "--env.task=hard", "--env.num_objects=2", "--env.max_attempts=2",
        f"--env.map_height={H}", f"--env.map_width={W}", "--env.camera_width=160", "--env.camera_height=120",
        "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={out}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    overall = info.get("overall", info)
    assert "pc_success" in json.dumps(overall)
