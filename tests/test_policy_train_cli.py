"""`lerobot-train --policy.type=uncgrasp` end to end on a tiny LeRobotDataset the test writes itself,
then the checkpoint loads (policy and processors, through LeRobot's factory) and acts; then a
fine-tuning run from that checkpoint (`--policy.path`) still sees the dense targets."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from lerobot_uncgrasp.constants import (
    ACTION,
    ACTION_NAMES,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    RAW_COLOR,
    TARGET_ACTION,
    TARGET_Q,
)

H, W = 24, 32
LEROBOT_TRAIN = Path(sys.executable).parent / "lerobot-train"
REPO_ID = "local/uncgrasp_tiny"


def write_tiny_dataset(root: Path) -> None:
    from lerobot.datasets import LeRobotDataset

    features = {
        OBS_COLOR: {"dtype": "image", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
        OBS_HEIGHT: {"dtype": "float32", "shape": (1, H, W), "names": None},
        OBS_MASK: {"dtype": "float32", "shape": (1, H, W), "names": None},
        # A raw camera frame the policy must ignore.
        RAW_COLOR: {"dtype": "image", "shape": (12, 16, 3), "names": ["height", "width", "channels"]},
        TARGET_Q: {"dtype": "float32", "shape": (H, W), "names": None},
        TARGET_ACTION: {"dtype": "float32", "shape": (2, H, W), "names": None},
        ACTION: {"dtype": "float32", "shape": (5,), "names": list(ACTION_NAMES)},
    }
    ds = LeRobotDataset.create(REPO_ID, fps=1, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for _ in range(2):
        for _ in range(3):
            q = np.zeros((H, W), np.float32)
            r, c = rng.integers(0, H - 6), rng.integers(0, W - 6)
            q[r : r + 6, c : c + 6] = 1.0
            color = np.full((H, W, 3), 40, np.uint8)
            color[q > 0] = 250
            ds.add_frame({
                OBS_COLOR: color,
                OBS_HEIGHT: (0.03 * q)[None],
                OBS_MASK: np.ones((1, H, W), np.float32),
                RAW_COLOR: rng.integers(0, 255, (12, 16, 3), dtype=np.uint8),
                TARGET_Q: q,
                TARGET_ACTION: np.zeros((2, H, W), np.float32),
                ACTION: np.zeros(5, np.float32),
                "task": "grasp",
            })
        ds.save_episode()
    ds.finalize()


def lerobot_train(args: list[str], cwd: Path) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    cmd = [str(LEROBOT_TRAIN), *args, "--steps=3", "--batch_size=2", "--save_freq=3", "--log_freq=1",
           "--num_workers=0", "--policy.device=cpu", "--policy.push_to_hub=false", "--trackio.enable=false"]
    result = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=240)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log[-4000:]
    return log


@pytest.mark.skipif(not LEROBOT_TRAIN.exists(), reason="lerobot-train is not installed beside this Python")
def test_lerobot_train_saves_a_checkpoint_that_loads_and_acts(tmp_path):
    root = tmp_path / "dataset"
    write_tiny_dataset(root)
    common = [f"--dataset.repo_id={REPO_ID}", f"--dataset.root={root}"]
    log = lerobot_train(
        ["--policy.type=uncgrasp", "--policy.critic=qr", "--policy.num_quantiles=4", "--policy.ensemble_size=2",
         "--policy.trunk_channels=[8,16]", f"--output_dir={tmp_path / 'run'}", *common],
        tmp_path,
    )
    assert "critic_dense_loss" in log  # the dense targets reached forward() through the preprocessor
    checkpoint = tmp_path / "run" / "checkpoints" / "last" / "pretrained_model"
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert (checkpoint / name).is_file(), name

    from lerobot.configs import PreTrainedConfig
    from lerobot.datasets import LeRobotDataset
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # what LeRobot's CLIs do: finds the installed plugin

    cfg = PreTrainedConfig.from_pretrained(checkpoint)
    cfg.pretrained_path = checkpoint
    dataset = LeRobotDataset(REPO_ID, root=root)
    policy = make_policy(cfg, ds_meta=dataset.meta)
    assert type(policy).__name__ == "UncGraspPolicy"
    assert (policy.config.critic, policy.config.ensemble_size, policy.config.map_height) == ("qr", 2, H)
    assert sorted(policy.config.input_features) == sorted([OBS_COLOR, OBS_HEIGHT, OBS_MASK])
    preprocessor, postprocessor = make_pre_post_processors(cfg, pretrained_path=str(checkpoint))
    frame = dataset[0]
    observation = {k: frame[k] for k in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)}
    with torch.no_grad():
        action = postprocessor(policy.select_action(preprocessor(observation)))
    assert action.shape == (1, 5) and torch.isfinite(action).all()
    grid = policy.config.grid
    assert grid.contains(action[0, 0].item(), action[0, 1].item())
    assert policy.last_selection["pixel"].shape == (1, 2)

    # Fine-tuning from the checkpoint: LeRobot rebuilds the processors from their JSON (with its
    # overrides); the targets must still reach forward().
    log = lerobot_train([f"--policy.path={checkpoint}", f"--output_dir={tmp_path / 'finetune'}", *common], tmp_path)
    assert "critic_dense_loss" in log
    assert (tmp_path / "finetune" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
