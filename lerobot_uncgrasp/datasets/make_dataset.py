"""Render bins in the twin, label them, write a LeRobotDataset (v3) (`uncgrasp-make-dataset`: `scripts/uncgrasp_make_dataset.py`).

    uncgrasp-make-dataset --repo_id=local/uncgrasp_pretrain_regular --num_scenes=300
    uncgrasp-make-dataset --config_path=configs/make_dataset.json --num_scenes=20 --root=/tmp/ds

One episode per scene and one frame per episode, holding the top-down maps (what the policy
reads), the raw D415 frames (what recomputes them), the heuristic targets (`lerobot_uncgrasp.datasets.labels`)
and, as `action`, the grasp at the best-rated cell. The calibration (cell, camera, grid, empty-bin
heights, label and generator settings) is stored under `meta/`. Scene i is built from
(seed, i) alone, so a killed run resumes where it stopped (see `datasets.writer`).
"""

import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm import tqdm

from lerobot_uncgrasp.cell.spec import CameraSpec, load_cell
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.constants import (
    ACTION,
    ACTION_NAMES,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    RAW_COLOR,
    RAW_DEPTH,
    SCENE_SEED,
    TARGET_ACTION,
    TARGET_Q,
    VIDEO_BACKEND,
)
from lerobot_uncgrasp.datasets.durable import atomic_write, atomic_write_json
from lerobot_uncgrasp.datasets.labels import LabelConfig, best_label_grasp, heuristic_labels
from lerobot_uncgrasp.datasets.writer import SceneDatasetWriter
from lerobot_uncgrasp.perception import TopDownMaps, project_to_grid

logger = logging.getLogger(__name__)

SCENE_INDEX = "scene.index"  # (1,) int64: i, the episode index
SCENE_NUM_OBJECTS = "scene.num_objects"  # (1,) int64: objects in the bin after settling
TASK = "pick the objects out of the bin"
CELL_METADATA = "meta/uncgrasp_cell.json"  # the cell as recorded (lerobot_uncgrasp.hub.cards reads it)
PRETRAIN_METADATA = "meta/uncgrasp_pretrain.json"  # grid, camera, labels, generator settings
EMPTY_BIN_HEIGHT = "meta/empty_bin_height.npy"  # (H, W) float32 metres, NaN where unseen
FORMAT = "uncgrasp-pretrain/1"
MM_PER_METRE = 1000.0


@dataclass
class MakeDatasetConfig:
    """Settings of `uncgrasp-make-dataset` (each one a `--flag`; nested ones dotted, `--labels.cup_diameter`)."""

    repo_id: str = "local/uncgrasp_pretrain_regular"
    root: str | None = None  # None: $HF_LEROBOT_HOME/<repo_id>
    num_scenes: int = 300
    seed: int = 0
    object_set: str = "regular"  # the paper pretrains on regular objects only
    min_objects: int = 5
    max_objects: int = 10
    cell: str = "franka_suction_cell"  # a folder of robots/ or a path to a cell.json
    map_height: int | None = None  # None: the cell's grid
    map_width: int | None = None
    camera_width: int | None = None  # None: the cell's D415 resolution
    camera_height: int | None = None
    store_camera_frames: bool = True  # keep the raw color and depth frames (what recomputes the maps)
    commit_every: int = 10  # scenes per dataset commit (each finished scene is durable at once anyway)
    labels: LabelConfig = field(default_factory=LabelConfig)
    push_to_hub: bool = False
    private: bool = False
    license: str = "apache-2.0"
    tags: list[str] = field(default_factory=lambda: ["uncgrasp", "suction-grasping", "bin-picking", "simulation", "pretraining"])

    def __post_init__(self):
        if self.num_scenes < 1:
            raise ValueError(f"num_scenes must be at least 1, got {self.num_scenes}")
        if (self.map_height is None) != (self.map_width is None):
            raise ValueError("Set both map_height and map_width, or neither")
        for name in ("map_height", "map_width", "camera_width", "camera_height"):
            value = getattr(self, name)
            if value is not None and value < 1:  # 0 would silently mean "the cell's default"
                raise ValueError(f"{name} must be a positive size or None (the cell's), got {value}")
        if not 1 <= self.min_objects <= self.max_objects:
            raise ValueError(f"Need 1 <= min_objects <= max_objects, got {self.min_objects}, {self.max_objects}")
        if self.commit_every < 1:
            raise ValueError(f"commit_every must be >= 1, got {self.commit_every}")

    @property
    def dataset_root(self) -> Path:
        if self.root:
            return Path(self.root).expanduser()
        from lerobot.utils.constants import HF_LEROBOT_HOME

        return HF_LEROBOT_HOME / self.repo_id

    def identity(self) -> dict:
        """What fixes the content of scene i: a rerun must agree on all of it to resume."""
        d = asdict(self)
        for k in ("repo_id", "root", "num_scenes", "commit_every", "push_to_hub", "private", "license", "tags"):
            d.pop(k)
        return d


class SceneSource(Protocol):
    """What the generator needs from a simulator (`lerobot_uncgrasp.sim.scene.BinScene` has it)."""

    camera: CameraSpec
    grid: WorkspaceGrid

    def reset(self, seed: int | None = None, object_set: str | None = None, num_objects: int | None = None) -> None: ...
    def render(self) -> tuple[np.ndarray, np.ndarray]: ...  # color (h, w, 3) uint8, depth (h, w) float32 m
    def empty_bin_maps(self) -> TopDownMaps: ...
    @property
    def objects_remaining(self) -> int: ...


def make_twin(cfg: MakeDatasetConfig) -> SceneSource:
    """The robosuite/MuJoCo twin of the cell, sized as `cfg` asks."""
    from lerobot_uncgrasp.sim.scene import BinScene, SceneConfig

    scene_cfg = SceneConfig(
        object_set=cfg.object_set, num_objects=(cfg.min_objects, cfg.max_objects),
        camera_width=cfg.camera_width, camera_height=cfg.camera_height,
        map_height=cfg.map_height, map_width=cfg.map_width,
    )
    return BinScene(scene_cfg, cell=cfg.cell)


def scene_seed(seed: int, index: int) -> int:
    """Seed of scene `index`: independent streams per (seed, index), stable across runs."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1, dtype=np.uint32)[0])


def scene_num_objects(seed: int, index: int, lo: int, hi: int) -> int:
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 1]))
    return int(rng.integers(lo, hi + 1))


def pretrain_features(grid_shape: tuple[int, int], camera_shape: tuple[int, int] | None) -> dict:
    """LeRobot features of the pretraining dataset (maps (H, W), raw frames (h, w) when given)."""
    H, W = grid_shape
    chw = ["channels", "height", "width"]
    one = {"shape": (1,), "names": None}
    features = {
        OBS_COLOR: {"dtype": "image", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
        OBS_HEIGHT: {"dtype": "float32", "shape": (1, H, W), "names": chw},
        OBS_MASK: {"dtype": "float32", "shape": (1, H, W), "names": chw},
        TARGET_Q: {"dtype": "float32", "shape": (H, W), "names": ["height", "width"]},
        TARGET_ACTION: {"dtype": "float32", "shape": (2, H, W), "names": chw},
        ACTION: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": list(ACTION_NAMES)},
        SCENE_INDEX: {"dtype": "int64", **one},
        SCENE_SEED: {"dtype": "int64", **one},
        SCENE_NUM_OBJECTS: {"dtype": "int64", **one},
    }
    if camera_shape is not None:
        h, w = camera_shape
        features[RAW_COLOR] = {"dtype": "image", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
        # A LeRobot depth image of uint16 millimetres, the D415's own z16 format (lossless for a 1 mm
        # sensor, and decoded far faster than a float array). LeRobot records depth_unit "mm" and
        # returns (1, h, w) float millimetres by default, metres with depth_output_unit="m".
        features[RAW_DEPTH] = {"dtype": "image", "shape": (h, w, 1), "names": ["height", "width", "channels"],
                               "info": {"is_depth_map": True}}
    return features


def scene_frame(
    index: int,
    seed: int,
    num_objects: int,
    color: np.ndarray,
    depth: np.ndarray,
    camera: CameraSpec,
    grid: WorkspaceGrid,
    background: np.ndarray | None,
    label_config: LabelConfig,
    store_camera_frames: bool,
) -> dict:
    """One scene's LeRobot frame: project, label, pick the best-rated grasp.

    Depth is first quantised to the stored whole millimetres, so the stored frame recomputes the
    stored maps exactly."""
    depth_mm = depth_to_millimetres(depth)
    depth = depth_mm.astype(np.float32) / MM_PER_METRE
    maps = project_to_grid(color, depth, camera, grid)
    labels = heuristic_labels(maps, grid.cell_size, background, label_config)
    action, _ = best_label_grasp(labels, maps, grid)
    frame = {
        OBS_COLOR: maps.color,
        OBS_HEIGHT: maps.height[None].astype(np.float32),
        OBS_MASK: maps.mask[None].astype(np.float32),
        TARGET_Q: labels.q,
        TARGET_ACTION: labels.action,
        ACTION: action,
        SCENE_INDEX: np.array([index], dtype=np.int64),
        SCENE_SEED: np.array([seed], dtype=np.int64),
        SCENE_NUM_OBJECTS: np.array([num_objects], dtype=np.int64),
        "task": TASK,
    }
    if store_camera_frames:
        frame[RAW_COLOR] = np.asarray(color, dtype=np.uint8)
        frame[RAW_DEPTH] = depth_mm[..., None]
    return frame


def depth_to_millimetres(depth: np.ndarray) -> np.ndarray:
    """Depth (h, w) float metres (0, NaN, inf = none) -> uint16 whole millimetres (0 = none)."""
    d = np.asarray(depth, dtype=np.float64)
    d = np.where(np.isfinite(d) & (d > 0), d, 0.0)
    mm = np.round(d * MM_PER_METRE)
    return np.where(mm <= np.iinfo(np.uint16).max, mm, 0).astype(np.uint16)


def empty_bin_background(source: SceneSource) -> np.ndarray:
    """(H, W) float32 empty-bin heights, NaN where the empty bin was not seen."""
    maps = source.empty_bin_maps()
    return np.where(maps.mask, maps.height, np.nan).astype(np.float32)


def camera_to_dict(camera: CameraSpec) -> dict:
    d = {k: getattr(camera, k) for k in ("width", "height", "fx", "fy", "cx", "cy", "depth_min", "depth_max")}
    d["T_base_camera"] = np.asarray(camera.T_base_camera, dtype=float).tolist()
    return d


def _metadata_writer(cfg: MakeDatasetConfig, camera: CameraSpec, grid: WorkspaceGrid, background: np.ndarray | None):
    cell = load_cell(cfg.cell)
    cell_record = {**cell.raw, "camera": {**cell.raw.get("camera", {}), **camera_to_dict(camera)},
                   "workspace": {**cell.raw.get("workspace", {}), "height": grid.height, "width": grid.width}}
    pretrain = {
        "format": FORMAT,
        "grid": {**asdict(grid), "cell_size": grid.cell_size},
        "camera": camera_to_dict(camera),
        "camera_depth": "uint16 millimetres as a LeRobot depth image (0 = no depth)",
        "labels": asdict(cfg.labels),
        "generator": cfg.identity(),
        "empty_bin_height_map": EMPTY_BIN_HEIGHT if background is not None else None,
    }

    def write(root: Path) -> None:
        atomic_write_json(root / CELL_METADATA, cell_record)
        atomic_write_json(root / PRETRAIN_METADATA, pretrain)
        if background is not None:
            atomic_write(root / EMPTY_BIN_HEIGHT, lambda f: np.save(f, background))

    return write


def _check_resume(root: Path, cfg: MakeDatasetConfig) -> None:
    path = root / PRETRAIN_METADATA
    if not path.is_file():
        return
    stored = json.loads(path.read_text()).get("generator", {})
    wanted = json.loads(json.dumps(cfg.identity()))
    if stored != wanted:
        diff = {k: (stored.get(k), wanted.get(k)) for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k)}
        raise ValueError(
            f"{root} was generated with other settings (stored, asked): {diff}. Resume with the same settings or use another --root."
        )


def make_dataset(cfg: MakeDatasetConfig, source: SceneSource | None = None) -> Path:
    """Generate (or finish) the dataset of `cfg`; returns its root. `source` defaults to the twin."""
    root = cfg.dataset_root
    _check_resume(root, cfg)
    own_source = source is None
    source = make_twin(cfg) if own_source else source
    try:
        camera, grid = source.camera, source.grid
        if (cfg.map_height or grid.height, cfg.map_width or grid.width) != grid.shape:
            raise ValueError(f"The scene source renders onto a {grid.shape} grid, the config asks for {cfg.map_height}x{cfg.map_width}")
        camera_shape = (camera.height, camera.width) if cfg.store_camera_frames else None
        features = pretrain_features(grid.shape, camera_shape)
        source.reset(seed=scene_seed(cfg.seed, 0), object_set=cfg.object_set, num_objects=cfg.min_objects)
        background = empty_bin_background(source)
        writer = SceneDatasetWriter(
            root, cfg.repo_id, features, fps=1, robot_type=load_cell(cfg.cell).name,
            on_commit=_metadata_writer(cfg, camera, grid, background),
        )
        if writer.num_committed > cfg.num_scenes:
            raise ValueError(
                f"{root} already holds {writer.num_committed} scenes, more than --num_scenes={cfg.num_scenes}: "
                f"a dataset is never shrunk; give --num_scenes>={writer.num_committed} to extend it or another --root"
            )
        todo = [i for i in range(cfg.num_scenes) if not writer.is_done(i)]
        if writer.num_committed or len(todo) < cfg.num_scenes:
            # print, not only log: the one line that tells a rerun it resumed (LeRobot's logging may be off)
            print(f"Resuming {root}: {cfg.num_scenes - len(todo)} of {cfg.num_scenes} scenes already done, {len(todo)} to go",
                  flush=True)
        since_commit = 0
        for index in tqdm(todo, desc="scenes", unit="scene", disable=not todo):
            seed = scene_seed(cfg.seed, index)
            source.reset(seed=seed, object_set=cfg.object_set,
                         num_objects=scene_num_objects(cfg.seed, index, cfg.min_objects, cfg.max_objects))
            color, depth = source.render()
            frame = scene_frame(index, seed, source.objects_remaining, color, depth, camera, grid, background,
                                cfg.labels, cfg.store_camera_frames)
            writer.add(index, frame)
            since_commit += 1
            if since_commit >= cfg.commit_every:
                writer.commit()
                since_commit = 0
        writer.commit()
        if writer.num_committed == 0:
            logger.warning("No scene was generated (num_scenes=%d)", cfg.num_scenes)
    finally:
        if own_source and hasattr(source, "close"):
            source.close()
        journal = root.parent / f"{root.name}.journal"
        if journal.is_dir() and not any(journal.iterdir()):
            journal.rmdir()  # nothing in flight: no empty <root>.journal/ left behind (refused runs included)
    if cfg.push_to_hub:
        push_pretrain_dataset(root, cfg)
    return root


def read_camera_depth(item: dict, loaded_unit: str = "mm") -> np.ndarray:
    """The raw depth (h, w) float32 metres (0 = none) of a dataset item.

    `loaded_unit` is the `depth_output_unit` the LeRobotDataset was opened with: "mm" (LeRobot's
    default, so also `lerobot-train`'s) or "m"."""
    if loaded_unit not in ("mm", "m"):
        raise ValueError(f"loaded_unit must be 'mm' or 'm', got {loaded_unit!r}")
    depth = item[RAW_DEPTH]
    depth = np.asarray(depth.numpy() if hasattr(depth, "numpy") else depth, dtype=np.float32)
    depth = depth.reshape(depth.shape[-2:])
    return depth / MM_PER_METRE if loaded_unit == "mm" else depth


def load_calibration(root: str | Path) -> dict:
    """The stored calibration: {'cell': ..., 'pretrain': ..., 'empty_bin_height': (H, W) or None}."""
    root = Path(root)
    pretrain = json.loads((root / PRETRAIN_METADATA).read_text())
    bg = root / EMPTY_BIN_HEIGHT
    return {
        "cell": json.loads((root / CELL_METADATA).read_text()),
        "pretrain": pretrain,
        "empty_bin_height": np.load(bg) if bg.is_file() else None,
    }


def render_pretrain_card(root: str | Path, repo_id: str, license: str = "apache-2.0") -> str:
    """The dataset card: `hub_cards/dataset_card.md` filled in, plus this dataset's labels and features."""
    from string import Template

    from lerobot_uncgrasp.hub.cards import DATASET_CARD

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    cal = load_calibration(root)
    pre, cam = cal["pretrain"], cal["pretrain"]["camera"]
    gen, lab, grid = pre["generator"], pre["labels"], pre["grid"]
    calibration = (
        f"Rendered in the twin of cell `{cal['cell'].get('name')}`: camera {cam['width']}x{cam['height']}, "
        f"fx={cam['fx']:.2f}, fy={cam['fy']:.2f}, cx={cam['cx']:.2f}, cy={cam['cy']:.2f}, "
        f"T_base_camera={json.dumps(cam['T_base_camera'])}. The cell is in `{CELL_METADATA}`, the grid, labels and "
        f"generator settings in `{PRETRAIN_METADATA}`, the empty-bin height map in `{EMPTY_BIN_HEIGHT}`."
    )
    card = Template(DATASET_CARD.read_text()).substitute(
        license=license,
        title=f"uncgrasp pretraining scenes {repo_id}",
        robot_type=info.get("robot_type") or "unknown",
        codebase_version=info.get("codebase_version", "v3.0"),
        episodes=info.get("total_episodes", 0),
        frames=info.get("total_frames", 0),
        successes="n/a",
        success_rate="heuristic labels, no grasp trials",
        tasks=f"`{TASK}`",
        calibration=calibration,
        repo_id=repo_id,
    )
    rows = "\n".join(
        f"| `{k}` | {ft['dtype']} {tuple(ft['shape'])} |" for k, ft in info["features"].items()
        if k not in ("timestamp", "frame_index", "episode_index", "index", "task_index")
    )
    details = f"""
## Pretraining scenes

The paper's offline data: {info.get('total_episodes', 0)} bins of {gen['min_objects']}-{gen['max_objects']} objects of the
*{gen['object_set']}* set (seed {gen['seed']}), one episode and one frame per bin, on a {grid['height']}x{grid['width']}
grid of {1000 * grid['cell_size']:.3f} mm cells. Made with `uncgrasp-make-dataset --num_scenes={info.get('total_episodes', 0)} --seed={gen['seed']} --object_set={gen['object_set']}`.

- Objects: background subtraction against the empty-bin height map (at least {1000 * lab['object_min_height']:.1f} mm above it).
- `target.q` = s / (s + sigma) * f: sigma the spread sqrt(1 - |mean n|^2) of the unit normals over a disc of the cup's
  diameter ({1000 * lab['cup_diameter']:.0f} mm), s = {lab['normal_std_scale']}, f the share of the disc with valid depth;
  0 off objects, at invalid cells and where the approach would tilt beyond {lab['max_tilt']} rad.
- `target.action`: the tilt (alpha, beta) approaching along the negative surface normal; `action`: the grasp at the best cell.
- `observation.camera_depth` is a LeRobot depth image of whole **millimetres** (0 = no depth): `LeRobotDataset` returns
  it in millimetres by default, in metres with `depth_output_unit="m"`. Dense maps carry per-channel statistics.
- Pretraining sees only regular objects; online learning and evaluation use the hard set and mixed bins.

| feature | dtype and shape |
|---|---|
{rows}

Train: `lerobot-train --config_path=configs/offline_mv.json --dataset.repo_id={repo_id}`.
"""
    return card + details


def push_pretrain_dataset(root: Path, cfg: MakeDatasetConfig) -> None:
    """Publish the pretraining dataset and then its card (LeRobot's push writes its own card first).
    (`lerobot_uncgrasp.hub.push_dataset` publishes a grasp-episode dataset.)"""
    from huggingface_hub import DatasetCard
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(cfg.repo_id, root=root, video_backend=VIDEO_BACKEND)
    ds.push_to_hub(tags=cfg.tags, license=cfg.license, private=cfg.private)
    DatasetCard(render_pretrain_card(root, cfg.repo_id, cfg.license)).push_to_hub(cfg.repo_id, repo_type="dataset")
