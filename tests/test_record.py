"""`uncgrasp-record` on the twin (for real) and on the real driver (panda_py / pyrealsense2 STAND-INS
of test_robot_real.py), with the operator's keys scripted through the injectable key source."""

from __future__ import annotations

import json
import shutil
import sys

import numpy as np
import pytest
from small_nets import THREE_LEVEL_NET
from test_robot_real import StandInPumpState, make_panda_py, make_pyrealsense2

from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig, FrankaSuctionCellSimConfig
from lerobot_uncgrasp.robot.record import RecordGraspsConfig, operator_label, record_grasps

H, W = 24, 32
SMALL = dict(map_height=H, map_width=W, device="cpu", **THREE_LEVEL_NET)


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    from checkpoints import save_untrained_checkpoint

    from lerobot_uncgrasp.policy import UncGraspConfig

    return save_untrained_checkpoint(UncGraspConfig(**SMALL), tmp_path_factory.mktemp("ckpt") / "pretrained_model")


@pytest.fixture
def cell(tmp_path):
    d = tmp_path / "cell"
    shutil.copytree(load_cell().directory, d)
    return d


def policy_config(policy_dir, **fields):
    """The checkpoint's policy config with `fields` on top, as `--policy.path=... --policy.<field>=...` gives it."""
    from lerobot.configs.policies import PreTrainedConfig

    return PreTrainedConfig.from_pretrained(str(policy_dir), cli_overrides=[f"--{k}={v}" for k, v in fields.items()])


def twin_config(cell, tmp_path, **kw):
    return FrankaSuctionCellSimConfig(
        cell=str(cell), map_height=H, map_width=W, num_objects=3, seed=5, camera_width=160, camera_height=120,
        calibration_dir=tmp_path / "calib", **kw,
    )


class ScriptedKeys:
    """Stand-in for the operator at the terminal: answers prompts from a list, records them."""

    def __init__(self, keys):
        self.keys, self.prompts = list(keys), []

    def __call__(self, prompt):
        self.prompts.append(prompt)
        return self.keys.pop(0) if self.keys else None


def read_frames(root):
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/test", root=root)
    return ds, [ds[i] for i in range(len(ds))]


def test_record_on_the_twin_writes_grasp_episodes_with_operator_overrides(policy_dir, cell, tmp_path):
    cfg = RecordGraspsConfig(
        robot=twin_config(cell, tmp_path), policy_path=str(policy_dir), repo_id="local/test", root=str(tmp_path / "ds"),
        policy=policy_config(policy_dir, ucb_schedule="cosine"), num_bins=2, attempts_per_bin=3, operator_labels=True,
    )
    keys = ScriptedKeys(["s", "", "f", "x", "f"])  # "x" is no key: asked again
    stats = record_grasps(cfg, keys=keys)
    assert stats["bins"] == 2 and 2 <= stats["attempts"] <= 6
    ds, frames = read_frames(tmp_path / "ds")
    assert ds.num_episodes == 2 and len(frames) == stats["attempts"]
    assert float(frames[0]["next.reward"]) == 1.0  # "s": the operator's label wins over the vacuum's
    assert all(f["task"] == "ucb/epistemic/cosine" for f in frames)
    grid = WorkspaceGrid().resized(H, W)
    for f in frames:
        row, col = (int(v) for v in f["grasp.pixel"])
        np.testing.assert_allclose(grid.pixel_to_xy(row, col), f["action"][:2].numpy(), atol=1e-5)
        assert np.isfinite(float(f["grasp.q"])) and f["observation.images.color"].shape == (3, H, W)
        assert f["observation.images.camera_color"].shape == (3, 120, 160) and f["observation.camera_depth"].shape == (120, 160)
    ends = [bool(f["next.done"]) for f in frames]
    assert sum(ends) == 2 and ends[-1]
    meta = json.loads((tmp_path / "ds" / "meta" / "uncgrasp_cell.json").read_text())
    assert meta["robot_type"] == "franka_suction_cell_sim" and meta["camera"]["T_base_camera"][2][3] == 0.75
    assert sum("vacuum says" in p for p in keys.prompts) == stats["attempts"] + 1


def test_record_on_the_real_driver_with_stand_ins_counts_vacuum_outcomes(policy_dir, cell, tmp_path, monkeypatch):
    log = []
    panda_py, libfranka = make_panda_py(log)
    monkeypatch.setitem(sys.modules, "panda_py", panda_py)
    monkeypatch.setitem(sys.modules, "panda_py.libfranka", libfranka)
    monkeypatch.setitem(sys.modules, "pyrealsense2", make_pyrealsense2())
    robot_cfg = FrankaSuctionCellConfig(cell=str(cell), map_height=H, map_width=W, include_camera_frames=False, calibration_dir=tmp_path / "c")
    cfg = RecordGraspsConfig(robot=robot_cfg, policy_path=str(policy_dir), repo_id="local/test", root=str(tmp_path / "ds"),
                             num_bins=2, attempts_per_bin=2, explore=False)
    from lerobot.robots.utils import make_robot_from_config

    robot = make_robot_from_config(robot_cfg)
    real_connect = robot.connect

    def connect_and_script_pump(calibrate=True):
        real_connect(calibrate)
        held = StandInPumpState(part_present=True, in_control_range=True, vacuum=500)
        panda_py.pumps[-1].states = [held, held, held, StandInPumpState()]  # grasp 1 holds; grasp 2 drops it in transport
    robot.connect = connect_and_script_pump
    keys = ScriptedKeys(["q"])  # asked to refill the bin between bins: stop
    stats = record_grasps(cfg, robot=robot, keys=keys)
    assert stats == {**stats, "bins": 1, "attempts": 2, "successes": 1, "errors": 0}
    assert keys.prompts == ["Refill the bin, then Enter (q to stop):"]
    _, frames = read_frames(tmp_path / "ds")
    assert [float(f["next.reward"]) for f in frames] == [1.0, 0.0] and not any(bool(f["grasp.explore"]) for f in frames)
    assert not robot.is_connected


def test_operator_label_keys():
    assert operator_label(True, ScriptedKeys([""]), "g") == (True, False)
    assert operator_label(True, ScriptedKeys(["f"]), "g") == (False, False)
    assert operator_label(False, ScriptedKeys(["?", "s"]), "g") == (True, False)
    assert operator_label(False, ScriptedKeys(["q"]), "g") == (False, True)
    assert operator_label(True, ScriptedKeys([]), "g") == (True, False)  # no answer keeps the vacuum's label


def test_recorded_episodes_are_pushed_to_a_stand_in_hub_with_their_card(policy_dir, cell, tmp_path, monkeypatch):
    import threading

    import huggingface_hub.constants as hf_constants
    from huggingface_hub import HfApi
    from test_hub import StandInHub

    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)  # the stand-in Hub lives on 127.0.0.1
    hub = StandInHub()
    threading.Thread(target=hub.serve_forever, daemon=True).start()
    try:
        cfg = RecordGraspsConfig(
            robot=twin_config(cell, tmp_path, include_camera_frames=False), policy_path=str(policy_dir), repo_id="user/grasps",
            root=str(tmp_path / "ds"), policy=policy_config(policy_dir, ucb_schedule="cosine"), attempts_per_bin=2, push_to_hub=True, sync_every_min=0.001,
        )
        stats = record_grasps(cfg, hub_api=HfApi(endpoint=hub.endpoint, token="hf_standin"))
    finally:
        hub.shutdown()
        hub.server_close()
    stored = hub.repos[("dataset", "user/grasps")]
    assert stats["pushed"].startswith(hub.endpoint) and "meta/uncgrasp_cell.json" in stored
    assert stats["synced"] is True  # the background sync's final push, before the explicit one
    card = stored["README.md"].decode()
    assert f"Frames: {stats['attempts']}" in card and "franka_suction_cell_sim" in card and "`ucb/epistemic/cosine`" in card


def test_a_cell_fault_mid_bin_stops_recording_and_keeps_the_attempts_before_it(policy_dir, cell, tmp_path, monkeypatch):
    from test_robot_real import StandInError

    from lerobot_uncgrasp.cell.grasp import CommunicationLost

    log = []
    panda_py, libfranka = make_panda_py(log)
    monkeypatch.setitem(sys.modules, "panda_py", panda_py)
    monkeypatch.setitem(sys.modules, "panda_py.libfranka", libfranka)
    monkeypatch.setitem(sys.modules, "pyrealsense2", make_pyrealsense2())
    robot_cfg = FrankaSuctionCellConfig(cell=str(cell), map_height=H, map_width=W, include_camera_frames=False, calibration_dir=tmp_path / "c")
    from lerobot.robots.utils import make_robot_from_config

    robot = make_robot_from_config(robot_cfg)
    real_connect = robot.connect

    def connect_then_lose_the_link_on_the_second_grasp(calibrate=True):
        real_connect(calibrate)
        arm = panda_py.arms[-1]
        arm.failures["move_to_joint_position"] = [None] * 3 + [StandInError("libfranka: UDP receive: Timeout")]
        arm.failures["recover"] = [StandInError("libfranka: Network: connection lost")]
    robot.connect = connect_then_lose_the_link_on_the_second_grasp
    cfg = RecordGraspsConfig(robot=robot_cfg, policy_path=str(policy_dir), repo_id="local/test", root=str(tmp_path / "ds"),
                             attempts_per_bin=5, explore=False)
    with pytest.raises(CommunicationLost):
        record_grasps(cfg, robot=robot)
    _, frames = read_frames(tmp_path / "ds")
    assert len(frames) == 1 and bool(frames[0]["next.done"])  # the grasp before the fault, its bin closed
    assert not robot.is_connected


def episode_seeds(root):
    """(episode index, scene seed) of every recorded bin, read from the dataset files."""
    import pyarrow.parquet as pq

    from lerobot_uncgrasp.constants import SCENE_SEED

    rows = set()
    for f in sorted((root / "data").glob("*/*.parquet")):
        t = pq.ParquetFile(f).read(columns=["episode_index", SCENE_SEED]).to_pydict()
        rows |= {(int(e), int(s[0] if isinstance(s, list) else s)) for e, s in zip(t["episode_index"], t[SCENE_SEED], strict=True)}
    return sorted(rows)


def test_a_rerun_after_a_kill_mid_bin_records_only_the_missing_bins_with_new_seeds(policy_dir, cell, tmp_path):
    from lerobot_uncgrasp.datasets.episodes import GraspAttempt, GraspEpisodeWriter
    from lerobot_uncgrasp.perception import TopDownMaps

    root = tmp_path / "ds"
    base = dict(robot=twin_config(cell, tmp_path, include_camera_frames=False), policy_path=str(policy_dir), repo_id="local/test", root=str(root),
                attempts_per_bin=2, explore=False)
    assert record_grasps(RecordGraspsConfig(num_bins=1, **base))["bins_total"] == 1
    # What a SIGKILL in the second bin leaves: its first attempt journaled, nothing folded in.
    writer = GraspEpisodeWriter(root, "local/test")
    maps = TopDownMaps(color=np.zeros((H, W, 3), np.uint8), height=np.zeros((H, W), np.float32), mask=np.ones((H, W), bool))
    writer.add_attempt(GraspAttempt(maps=maps, action=np.array([0.5, 0, 0, 0, 0], np.float32), success=False,
                                    pixel=np.zeros(2, np.int64), scene_seed=6, policy_step=2))
    stats = record_grasps(RecordGraspsConfig(num_bins=3, **base))  # --num_bins is the total
    assert stats["bins"] == 1 and stats["bins_total"] == 3, stats  # the journaled bin closed, one new bin recorded
    seeds = [s for _, s in episode_seeds(root)]
    assert seeds == [5, 6, 7]  # no scene recorded twice: the new bin takes the seed after the last
    _, frames = read_frames(root)
    steps = [int(f["grasp.policy_step"]) for f in frames]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)  # the policy step goes on, never repeats
    again = record_grasps(RecordGraspsConfig(num_bins=3, **base))
    assert again["bins"] == 0 and again["attempts"] == 0 and again["bins_total"] == 3
    assert [s for _, s in episode_seeds(root)] == [5, 6, 7]


def test_a_refused_run_leaves_no_journal_folder(policy_dir, cell, tmp_path):
    root = tmp_path / "ds"
    robot = twin_config(cell, tmp_path)
    robot.map_height, robot.map_width = 48, 64  # the policy's maps are 24 x 32
    with pytest.raises(ValueError, match="policy's maps live on"):
        record_grasps(RecordGraspsConfig(robot=robot, policy_path=str(policy_dir), repo_id="local/test", root=str(root)))
    assert not root.exists() and not (tmp_path / "ds.journal").exists()
