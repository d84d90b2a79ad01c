"""The generator -> trainer path: `uncgrasp-make-dataset` output trained by LeRobot's own `lerobot-train`."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK, TARGET_Q
from lerobot_uncgrasp.datasets.make_dataset import MakeDatasetConfig, make_dataset

REPO = Path(__file__).resolve().parents[1]
LEROBOT_TRAIN = Path(sys.executable).parent / "lerobot-train"
REPO_ID = "local/test_offline_train"


@pytest.fixture(scope="module")
def twin_dataset(tmp_path_factory):
    """Three scenes of the real twin at 160x120 pixels on a 24x32 grid."""
    pytest.importorskip("robosuite")
    root = tmp_path_factory.mktemp("offline") / "ds"
    cfg = MakeDatasetConfig(repo_id=REPO_ID, root=str(root), num_scenes=3, map_height=24, map_width=32,
                            camera_width=160, camera_height=120, min_objects=5, max_objects=6)
    return make_dataset(cfg)


def _train(config: str, dataset_root: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [str(LEROBOT_TRAIN), f"--config_path={REPO / 'configs' / config}", f"--dataset.repo_id={REPO_ID}",
           f"--dataset.root={dataset_root}", f"--output_dir={out}", "--steps=3", "--save_freq=3", "--log_freq=1",
           "--num_workers=0", "--batch_size=2", "--policy.device=cpu", "--policy.trunk_channels=[8,16]",
           "--policy.head_hidden=8", *extra]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl"}
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("critic, config", [("mv", "offline_mv_quick.json"), ("qr", "offline_qr_quick.json")])
def test_lerobot_train_on_generated_dataset_saves_a_loadable_checkpoint(twin_dataset, tmp_path, critic, config):
    run = _train(config, twin_dataset, tmp_path / "train")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    ckpt = tmp_path / "train" / "checkpoints" / "000003" / "pretrained_model"
    for name in ("config.json", "model.safetensors", "train_config.json", "policy_preprocessor.json"):
        assert (ckpt / name).is_file(), name
    train_cfg = json.loads((ckpt / "train_config.json").read_text())
    assert train_cfg["policy"]["critic"] == critic and train_cfg["policy"]["augmentation"] is True
    assert train_cfg["policy"]["ensemble_size"] == 3 and train_cfg["policy"]["push_to_hub"] is False
    assert "critic_dense_loss" in run.stdout + run.stderr  # the dense (offline) objective ran

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    policy = UncGraspPolicy.from_pretrained(ckpt)
    policy.eval()
    assert policy.config.critic == critic and (policy.config.map_height, policy.config.map_width) == (24, 32)
    item = LeRobotDataset(REPO_ID, root=twin_dataset)[0]
    batch = {k: item[k][None] for k in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)}
    action = policy.select_action(batch)
    assert action.shape == (1, 5) and torch.isfinite(action).all()
    assert 0.3 <= float(action[0, 0]) <= 0.7 and -0.15 <= float(action[0, 1]) <= 0.15
    assert float(item[TARGET_Q].max()) > 0


def test_configs_carry_the_paper_recipe():
    for critic in ("mv", "qr"):
        cfg = json.loads((REPO / "configs" / f"offline_{critic}.json").read_text())
        assert (cfg["steps"], cfg["batch_size"], cfg["save_freq"]) == (4000, 12, 500)
        p = cfg["policy"]
        assert p["type"] == "uncgrasp" and p["critic"] == critic and p["ensemble_size"] == 3
        # 1e-3, not the paper's 1e-4: docs/results/offline_fit/report.md
        assert p["actor_lr"] == p["critic_lr"] == 1e-3 and p["augmentation"] is True and p["push_to_hub"] is False
        made = json.loads((REPO / "configs" / "make_dataset.json").read_text())
        assert cfg["dataset"]["repo_id"] == made["repo_id"] and cfg["dataset"]["root"] == made["root"]
        quick = json.loads((REPO / "configs" / f"offline_{critic}_quick.json").read_text())
        made_quick = json.loads((REPO / "configs" / "make_dataset_quick.json").read_text())
        assert quick["dataset"]["root"] == made_quick["root"] and quick["dataset"]["repo_id"] == made_quick["repo_id"]


def test_online_learners_mix_in_the_pretraining_frames(twin_dataset):
    """`--offline_fraction`: a learner holds the pretraining frames decoded once, and a batch of
    them trains the policy on its dense targets."""
    import numpy as np

    from lerobot_uncgrasp.online.learner import load_offline_frames
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    frames = load_offline_frames(REPO_ID, str(twin_dataset))
    assert frames[OBS_COLOR].shape == (3, 3, 24, 32) and frames[TARGET_Q].shape[0] == 3
    assert float(frames[OBS_COLOR].max()) <= 1.0 and torch.isfinite(frames[OBS_HEIGHT]).all()
    policy = UncGraspPolicy(UncGraspConfig(map_height=24, map_width=32, trunk_channels=[8, 16], head_hidden=8)).train()
    idx = torch.from_numpy(np.array([0, 2]))
    loss, logs = policy.forward({k: v[idx] for k, v in frames.items()})
    assert torch.isfinite(loss) and "critic_dense_loss" in logs and "bc_loss" in logs
