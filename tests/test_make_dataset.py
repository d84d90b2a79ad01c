"""uncgrasp-make-dataset: twin scenes -> labels -> LeRobotDataset, resumable, with its card.

Most tests render with `AnalyticBin`, a ray-cast bin of boxes (no physics), so they run in
seconds; `test_twin_scenes_make_a_dataset` runs the real MuJoCo twin end to end.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from lerobot_uncgrasp.cell.spec import CameraSpec, load_cell
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.constants import (
    ACTION,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    PRETRAINING_FRAME_KEYS,
    RAW_COLOR,
    RAW_DEPTH,
    TARGET_ACTION,
    TARGET_Q,
)
from lerobot_uncgrasp.datasets.labels import LabelConfig, heuristic_labels
from lerobot_uncgrasp.datasets.make_dataset import (
    CELL_METADATA,
    EMPTY_BIN_HEIGHT,
    PRETRAIN_METADATA,
    SCENE_INDEX,
    SCENE_NUM_OBJECTS,
    MakeDatasetConfig,
    load_calibration,
    make_dataset,
    read_camera_depth,
    render_pretrain_card,
)
from lerobot_uncgrasp.perception import project_to_grid

REPO = Path(__file__).resolve().parents[1]


class AnalyticBin:
    """A stand-in simulator for fast tests: axis-aligned boxes on the floor, ray-cast exactly
    (tops only, as a camera straight above sees them), with the twin's scene API."""

    def __init__(self, camera_width=160, camera_height=120, map_height=24, map_width=32, crash_at_reset=None):
        cam = load_cell().camera
        k = camera_width / cam.width
        self.camera = CameraSpec(camera_width, camera_height, cam.fx * k, cam.fy * k, cam.cx * k, cam.cy * k,
                                 cam.T_base_camera, cam.depth_min, cam.depth_max)
        self.grid = WorkspaceGrid(height=map_height, width=map_width)
        self.boxes = []
        self.resets = 0
        self.crash_at_reset = crash_at_reset

    def reset(self, seed=None, object_set=None, num_objects=None):
        self.resets += 1
        if self.crash_at_reset is not None and self.resets == self.crash_at_reset:
            os.kill(os.getpid(), signal.SIGKILL)
        rng = np.random.default_rng(seed)
        n = 5 if num_objects is None else num_objects
        self.boxes = [(rng.uniform(0.36, 0.64), rng.uniform(-0.1, 0.1), rng.uniform(0.025, 0.06), rng.uniform(0.025, 0.06),
                       rng.uniform(0.01, 0.06), rng.integers(0, 256, 3)) for _ in range(n)]

    @property
    def objects_remaining(self):
        return len(self.boxes)

    def _cast(self, boxes):
        cam = self.camera
        v, u = np.mgrid[0:cam.height, 0:cam.width]
        rays = np.stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones(u.shape)], -1)
        R, o = cam.T_base_camera[:3, :3], cam.T_base_camera[:3, 3]
        d = rays @ R.T
        depth = (0.0 - o[2]) / d[..., 2]  # the floor; camera z of a unit-z ray is the ray parameter
        color = np.full((*depth.shape, 3), 90, np.uint8)
        for x, y, hx, hy, h, rgb in sorted(boxes, key=lambda b: b[4]):
            t = (h - o[2]) / d[..., 2]
            px, py = o[0] + t * d[..., 0], o[1] + t * d[..., 1]
            hit = (np.abs(px - x) <= hx) & (np.abs(py - y) <= hy) & (t < depth)
            depth = np.where(hit, t, depth)
            color[hit] = rgb
        return color, depth.astype(np.float32)

    def render(self):
        color, depth = self._cast(self.boxes)
        depth[::17, ::13] = 0.0  # some invalid pixels, as a stereo sensor has
        return color, depth

    def empty_bin_maps(self):
        return project_to_grid(*self._cast([]), self.camera, self.grid)


def _cfg(tmp_path, **kw):
    kw.setdefault("num_scenes", 4)
    return MakeDatasetConfig(repo_id="local/test_pretrain", root=str(tmp_path / "ds"), map_height=24, map_width=32,
                             camera_width=160, camera_height=120, min_objects=2, max_objects=4, commit_every=2, **kw)


def _open(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("local/test_pretrain", root=root)


def test_dataset_holds_maps_frames_targets_and_calibration(tmp_path):
    cfg = _cfg(tmp_path, num_scenes=3)
    root = make_dataset(cfg, AnalyticBin())
    ds = _open(root)
    assert ds.meta.total_episodes == 3 and len(ds) == 3
    item = ds[1]
    assert item[OBS_COLOR].shape == (3, 24, 32) and item[OBS_HEIGHT].shape == (1, 24, 32)
    assert item[OBS_MASK].shape == (1, 24, 32) and item[TARGET_ACTION].shape == (2, 24, 32)
    assert item[TARGET_Q].shape == (24, 32) and item[ACTION].shape == (5,)
    assert set(PRETRAINING_FRAME_KEYS) <= set(ds.features) and "target.mask" not in ds.features  # the valid mask is the labels' mask
    assert item[RAW_COLOR].shape == (3, 120, 160) and item[RAW_DEPTH].shape == (1, 120, 160)
    assert [int(ds[i][SCENE_INDEX]) for i in range(3)] == [0, 1, 2] and int(item[SCENE_NUM_OBJECTS]) in (2, 3, 4)
    assert float(item[TARGET_Q].max()) > 0.5  # box tops are flat

    # The stored frames and calibration recompute the stored maps and targets.
    cal = load_calibration(root)
    c = cal["pretrain"]["camera"]
    camera = CameraSpec(c["width"], c["height"], c["fx"], c["fy"], c["cx"], c["cy"], np.array(c["T_base_camera"]),
                        c["depth_min"], c["depth_max"])
    g = cal["pretrain"]["grid"]
    grid = WorkspaceGrid(g["x_min"], g["x_max"], g["y_min"], g["y_max"], g["floor_z"], g["height"], g["width"])
    raw_color = (item[RAW_COLOR].permute(1, 2, 0) * 255).round().byte().numpy()
    maps = project_to_grid(raw_color, read_camera_depth(item), camera, grid)
    np.testing.assert_allclose(maps.height, item[OBS_HEIGHT][0].numpy(), atol=1e-6)
    np.testing.assert_array_equal(maps.mask, item[OBS_MASK][0].numpy() > 0.5)
    labels = heuristic_labels(maps, grid.cell_size, cal["empty_bin_height"], LabelConfig(**cal["pretrain"]["labels"]))
    np.testing.assert_allclose(labels.q, item[TARGET_Q].numpy(), atol=1e-5)
    assert cal["cell"]["name"] == "franka_suction_cell" and cal["empty_bin_height"].shape == (24, 32)
    assert (root / CELL_METADATA).is_file() and (root / EMPTY_BIN_HEIGHT).is_file()

    # Dense maps get per-channel stats (not one number per pixel).
    stats = json.loads((root / "meta" / "stats.json").read_text())
    assert np.shape(stats[OBS_HEIGHT]["mean"]) == (1, 1, 1) and np.shape(stats[TARGET_ACTION]["std"]) == (2, 1, 1)
    assert np.shape(stats[TARGET_Q]["max"]) == (1, 1) and np.shape(stats[RAW_DEPTH]["mean"]) == (1, 1, 1)


def test_camera_depth_units_are_explicit(tmp_path):
    """Stored as whole millimetres; LeRobot reads mm by default and metres on request."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_uncgrasp.datasets.make_dataset import scene_num_objects, scene_seed

    source = AnalyticBin()
    root = make_dataset(_cfg(tmp_path, num_scenes=1), source)
    source.reset(seed=scene_seed(0, 0), num_objects=scene_num_objects(0, 0, 2, 4))
    _, depth = source.render()
    info = json.loads((root / "meta" / "info.json").read_text())["features"][RAW_DEPTH]["info"]
    assert info["is_depth_map"] and info["depth_unit"] == "mm"
    as_mm = _open(root)[0][RAW_DEPTH]
    np.testing.assert_array_equal(as_mm[0].numpy(), np.round(depth * 1000))  # default: millimetres
    metres = read_camera_depth(_open(root)[0])
    np.testing.assert_allclose(metres, depth, atol=5e-4)
    assert metres[0, 0] == 0 and metres.dtype == np.float32  # no depth stays 0, never a value
    in_m = LeRobotDataset("local/test_pretrain", root=root, depth_output_unit="m")[0]
    np.testing.assert_allclose(read_camera_depth(in_m, loaded_unit="m"), metres, atol=1e-6)
    with pytest.raises(ValueError, match="loaded_unit"):
        read_camera_depth(in_m, loaded_unit="cm")


def test_rerun_after_sigkill_resumes_without_loss_or_duplicates(tmp_path):
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_make_dataset import AnalyticBin, _cfg
        from pathlib import Path
        from lerobot_uncgrasp.datasets.make_dataset import make_dataset
        make_dataset(_cfg(Path({str(tmp_path)!r}), num_scenes=4), AnalyticBin(crash_at_reset=int(sys.argv[1])))
    """)
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    # Reset 1 renders the empty bin; reset 5 is scene 3: scenes 0-2 are done, 0-1 committed.
    run = subprocess.run([sys.executable, "-c", script, "5"], env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == -signal.SIGKILL, run.stderr[-2000:]
    assert _open(tmp_path / "ds").meta.total_episodes == 2
    journal = sorted(p.name for p in (tmp_path / "ds.journal").glob("scene_*.npz"))
    assert journal == ["scene_000002.npz"]

    source = AnalyticBin()
    make_dataset(_cfg(tmp_path, num_scenes=4), source)
    assert source.resets == 1 + 1  # the empty bin, then only scene 3
    ds = _open(tmp_path / "ds")
    assert [int(ds[i][SCENE_INDEX]) for i in range(len(ds))] == [0, 1, 2, 3]
    assert ds.meta.total_episodes == 4 and not list((tmp_path / "ds.journal").glob("scene_*"))

    fresh = make_dataset(_cfg(tmp_path / "fresh", num_scenes=4), AnalyticBin())
    ref = _open(fresh)
    for i in range(4):
        np.testing.assert_array_equal(ds[i][TARGET_Q].numpy(), ref[i][TARGET_Q].numpy())


def test_crash_inside_a_commit_is_rolled_back(tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    make_dataset(_cfg(tmp_path, num_scenes=2), AnalyticBin())
    real_finalize = LeRobotDataset.finalize

    def crash(self):
        raise RuntimeError("power cut")

    monkeypatch.setattr(LeRobotDataset, "finalize", crash)
    with pytest.raises(RuntimeError, match="power cut"):
        make_dataset(_cfg(tmp_path, num_scenes=4), AnalyticBin())
    monkeypatch.setattr(LeRobotDataset, "finalize", real_finalize)
    assert (tmp_path / "ds.journal" / "commit_in_progress.json").exists()
    make_dataset(_cfg(tmp_path, num_scenes=4), AnalyticBin())
    ds = _open(tmp_path / "ds")
    assert [int(ds[i][SCENE_INDEX]) for i in range(len(ds))] == [0, 1, 2, 3]


def test_resume_with_other_settings_is_refused(tmp_path):
    make_dataset(_cfg(tmp_path, num_scenes=1), AnalyticBin())
    with pytest.raises(ValueError, match="other settings"):
        make_dataset(_cfg(tmp_path, num_scenes=2, seed=7), AnalyticBin())


def test_refuses_to_write_into_a_foreign_folder(tmp_path):
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError):
        make_dataset(_cfg(tmp_path, num_scenes=1), AnalyticBin())
    assert (tmp_path / "ds" / "notes.txt").read_text() == "mine"


def test_card_and_push_to_hub(tmp_path, monkeypatch):
    """The Hub is unreachable here: its two upload calls are replaced by recorders."""
    from huggingface_hub import DatasetCard
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    calls = []
    monkeypatch.setattr(LeRobotDataset, "push_to_hub", lambda self, **kw: calls.append(("data", self.repo_id, kw)))
    monkeypatch.setattr(DatasetCard, "push_to_hub", lambda self, repo_id, repo_type: calls.append(("card", repo_id, self.content)))
    root = make_dataset(_cfg(tmp_path, num_scenes=2, push_to_hub=True), AnalyticBin())
    assert [c[0] for c in calls] == ["data", "card"] and calls[0][1] == "local/test_pretrain"
    card = calls[1][2]
    assert card == render_pretrain_card(root, "local/test_pretrain")
    assert card.startswith("---\nlicense: apache-2.0") and "$" not in card.split("## Pretraining")[0]
    for text in ("uncgrasp pretraining scenes local/test_pretrain", "Episodes: 2", "2-4 objects", "*regular* set",
                 "24x32", "target.q", "metres", PRETRAIN_METADATA, "fx=153.75"):
        assert text in card, text


def test_cli_reads_config_files_and_dotted_overrides(tmp_path, monkeypatch):
    from lerobot.configs import parser

    seen = []

    def capture(cfg: MakeDatasetConfig):
        seen.append(cfg)

    for name in ("make_dataset.json", "make_dataset_quick.json"):
        monkeypatch.setattr(sys, "argv", ["uncgrasp-make-dataset", f"--config_path={REPO / 'configs' / name}",
                                          "--num_scenes=7", "--labels.cup_diameter=0.04", f"--root={tmp_path}"])
        parser.wrap()(capture)()
    full, quick = seen
    assert full.num_scenes == quick.num_scenes == 7 and full.labels.cup_diameter == 0.04 and full.root == str(tmp_path)
    assert (full.object_set, full.min_objects, full.max_objects) == ("regular", 5, 10)
    assert json.loads((REPO / "configs" / "make_dataset.json").read_text())["num_scenes"] == 300


def test_twin_scenes_make_a_dataset(tmp_path):
    """The real generator path: the MuJoCo twin renders, the dataset stores it."""
    pytest.importorskip("robosuite")
    cfg = MakeDatasetConfig(repo_id="local/test_pretrain", root=str(tmp_path / "ds"), num_scenes=2, map_height=24,
                            map_width=32, camera_width=160, camera_height=120, min_objects=5, max_objects=6)
    root = make_dataset(cfg)
    ds = _open(root)
    assert ds.meta.total_episodes == 2
    for i in range(2):
        item = ds[i]
        assert 1 <= int(item[SCENE_NUM_OBJECTS]) <= 6
        assert float(item[OBS_MASK].mean()) > 0.5 and float(item[TARGET_Q].max()) > 0
        x, y = float(item[ACTION][0]), float(item[ACTION][1])
        assert 0.3 <= x <= 0.7 and -0.15 <= y <= 0.15
    assert load_calibration(root)["empty_bin_height"] is not None


def test_bad_settings_fail_clearly():
    with pytest.raises(ValueError, match="min_objects"):
        MakeDatasetConfig(min_objects=6, max_objects=5)
    with pytest.raises(ValueError, match="num_scenes"):
        MakeDatasetConfig(num_scenes=-1)


def test_a_rerun_with_fewer_scenes_or_zero_sizes_is_refused_and_resuming_says_so(tmp_path, capsys):
    root = make_dataset(_cfg(tmp_path, num_scenes=2), AnalyticBin())
    with pytest.raises(ValueError, match=r"already holds 2 scenes, more than --num_scenes=1"):
        make_dataset(_cfg(tmp_path, num_scenes=1), AnalyticBin())
    assert not (root.parent / f"{root.name}.journal").exists()  # the refused run left no empty journal
    capsys.readouterr()
    make_dataset(_cfg(tmp_path, num_scenes=3), AnalyticBin())
    assert f"Resuming {root}: 2 of 3 scenes already done, 1 to go" in capsys.readouterr().out
    for bad in (dict(num_scenes=0), dict(map_height=0, map_width=0), dict(camera_width=0)):
        with pytest.raises(ValueError, match="num_scenes must be at least 1|must be a positive size"):
            MakeDatasetConfig(**bad)
