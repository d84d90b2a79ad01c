"""Grasp episodes as a LeRobotDataset, written so that a killed process loses at most one attempt.

Schema: one episode per bin, one frame per grasp attempt (a grasp is a one-step RL episode, the
bin is the LeRobot episode). Each frame holds the top-down maps the decision was made on, the
executed action, the outcome and what the policy thought of it:

    observation.images.color   (H, W, 3) image       top-down color map (reads back (3, H, W) in [0, 1])
    observation.height         (1, H, W) float32      metres above the bin floor (stored in metres)
    observation.valid_mask     (1, H, W) float32      1 where depth was valid
    action                     (5,) float32           x, y, z [m], alpha, beta [rad]
    next.reward                (1,) float32           1 success, 0 failure
    next.done                  (1,) bool              last attempt of the bin
    grasp.pixel                (2,) int64             row, col of the executed pixel
    grasp.q / grasp.uncertainty (1,) float32          the policy's Q and the uncertainty UCB used there
    grasp.ucb_ratio            (1,) float32           delta at decision time (0 when not UCB)
    grasp.explore              (1,) bool              whether the decision explored
    grasp.policy_step          (1,) int64             learner step of the weights that decided
    grasp.error                (1,) bool              the attempt raised (counted as a failure)
    grasp.objects_remaining    (1,) int64             objects left in the bin after the attempt
    scene.seed                 (1,) int64             the seed that built the bin (-1 unknown; datasets
                                                      written before it was named so hold episode.scene_seed)
  optional, with `camera_shape=(h, w)`:
    observation.images.camera_color (h, w, 3) image, observation.camera_depth (h, w) float32 metres

The strategy (e.g. "ucb/epistemic/cosine") is the frame's LeRobot `task` string.

Crash safety: LeRobot's v3 writer buffers episode metadata and keeps parquet footers open until
`finalize()`, so a SIGKILL in the middle of recording would lose (or corrupt) whole episodes.
`GraspEpisodeWriter` therefore writes every attempt first to an append-only journal next to the
dataset (one atomically renamed `.npz` per attempt) and folds a finished bin into the dataset in
a small transaction (resume, add frames, save, finalize; metadata backed up before and restored
on a crash). Reopening the writer rolls back a half-folded bin, drops journals that were already
committed, and hands back the attempts of the bin in flight, so nothing is lost or duplicated.
"""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_uncgrasp.constants import (
    ACTION,
    ACTION_NAMES,
    DONE,
    GRASP_PIXEL,
    GRASP_Q,
    GRASP_UNCERTAINTY,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    RAW_COLOR,
    RAW_DEPTH,
    REWARD,
    SCENE_SEED,
    VIDEO_BACKEND,
)
from lerobot_uncgrasp.datasets.durable import FoldTransaction, atomic_write
from lerobot_uncgrasp.datasets.lerobot_adapter import per_channel_map_stats
from lerobot_uncgrasp.perception.topdown import TopDownMaps

logger = logging.getLogger(__name__)

GRASP_UCB_RATIO = "grasp.ucb_ratio"
GRASP_EXPLORE = "grasp.explore"
GRASP_POLICY_STEP = "grasp.policy_step"
GRASP_ERROR = "grasp.error"
GRASP_OBJECTS_REMAINING = "grasp.objects_remaining"
LEGACY_SCENE_SEED = "episode.scene_seed"  # SCENE_SEED's name in grasp episodes recorded before; still read and resumed

EPISODE_FPS = 1  # one attempt per "second": LeRobot needs an fps; timestamps are attempt indices
DEFAULT_TASK = "pick the objects out of the bin"


def grasp_episode_features(grid_shape: tuple[int, int], camera_shape: tuple[int, int] | None = None) -> dict:
    """LeRobot features of a grasp-episode dataset for maps of `grid_shape` (H, W).

    `camera_shape` (h, w) adds the raw camera color and depth frames.
    """
    H, W = (int(s) for s in grid_shape)
    if H < 1 or W < 1:
        raise ValueError(f"grid_shape must be positive (H, W), got {grid_shape}")
    one = (1,)
    features = {
        OBS_COLOR: {"dtype": "image", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
        OBS_HEIGHT: {"dtype": "float32", "shape": (1, H, W), "names": ["channels", "height", "width"]},
        OBS_MASK: {"dtype": "float32", "shape": (1, H, W), "names": ["channels", "height", "width"]},
        ACTION: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": list(ACTION_NAMES)},
        REWARD: {"dtype": "float32", "shape": one, "names": None},
        DONE: {"dtype": "bool", "shape": one, "names": None},
        GRASP_PIXEL: {"dtype": "int64", "shape": (2,), "names": ["row", "col"]},
        GRASP_Q: {"dtype": "float32", "shape": one, "names": None},
        GRASP_UNCERTAINTY: {"dtype": "float32", "shape": one, "names": None},
        GRASP_UCB_RATIO: {"dtype": "float32", "shape": one, "names": None},
        GRASP_EXPLORE: {"dtype": "bool", "shape": one, "names": None},
        GRASP_POLICY_STEP: {"dtype": "int64", "shape": one, "names": None},
        GRASP_ERROR: {"dtype": "bool", "shape": one, "names": None},
        GRASP_OBJECTS_REMAINING: {"dtype": "int64", "shape": one, "names": None},
        SCENE_SEED: {"dtype": "int64", "shape": one, "names": None},
    }
    if camera_shape is not None:
        h, w = (int(s) for s in camera_shape)
        features[RAW_COLOR] = {"dtype": "image", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
        features[RAW_DEPTH] = {"dtype": "float32", "shape": (h, w), "names": ["height", "width"]}
    return features


@dataclass
class GraspAttempt:
    """One grasp attempt: the maps it was decided on, what was done, what happened."""

    maps: TopDownMaps
    action: np.ndarray  # (5,) x, y, z, alpha, beta
    success: bool
    pixel: tuple[int, int] | np.ndarray  # (row, col)
    q: float = float("nan")
    uncertainty: float = float("nan")
    ucb_ratio: float = 0.0
    explore: bool = False
    policy_step: int = 0
    error: bool = False
    objects_remaining: int = -1
    done: bool = False
    scene_seed: int = -1
    raw_color: np.ndarray | None = None  # (h, w, 3) uint8
    raw_depth: np.ndarray | None = None  # (h, w) float32 metres
    task: str = DEFAULT_TASK

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Flat arrays for the journal (np.savez)."""
        a = {
            "color": np.asarray(self.maps.color, dtype=np.uint8),
            "height": np.asarray(self.maps.height, dtype=np.float32),
            "mask": np.asarray(self.maps.mask, dtype=bool),
            "action": np.asarray(self.action, dtype=np.float32).reshape(-1),
            "success": np.asarray(bool(self.success)),
            "pixel": np.asarray(self.pixel, dtype=np.int64).reshape(2),
            "q": np.asarray(self.q, dtype=np.float32),
            "uncertainty": np.asarray(self.uncertainty, dtype=np.float32),
            "ucb_ratio": np.asarray(self.ucb_ratio, dtype=np.float32),
            "explore": np.asarray(bool(self.explore)),
            "policy_step": np.asarray(int(self.policy_step), dtype=np.int64),
            "error": np.asarray(bool(self.error)),
            "objects_remaining": np.asarray(int(self.objects_remaining), dtype=np.int64),
            "done": np.asarray(bool(self.done)),
            "scene_seed": np.asarray(int(self.scene_seed), dtype=np.int64),
            "task": np.asarray(self.task),
        }
        if self.raw_color is not None:
            a["raw_color"] = np.asarray(self.raw_color, dtype=np.uint8)
        if self.raw_depth is not None:
            a["raw_depth"] = np.asarray(self.raw_depth, dtype=np.float32)
        return a

    @classmethod
    def from_arrays(cls, a) -> GraspAttempt:
        return cls(
            maps=TopDownMaps(color=a["color"], height=a["height"], mask=a["mask"].astype(bool)),
            action=a["action"],
            success=bool(a["success"]),
            pixel=a["pixel"],
            q=float(a["q"]),
            uncertainty=float(a["uncertainty"]),
            ucb_ratio=float(a["ucb_ratio"]),
            explore=bool(a["explore"]),
            policy_step=int(a["policy_step"]),
            error=bool(a["error"]),
            objects_remaining=int(a["objects_remaining"]),
            done=bool(a["done"]),
            scene_seed=int(a["scene_seed"]),
            raw_color=a["raw_color"] if "raw_color" in a else None,
            raw_depth=a["raw_depth"] if "raw_depth" in a else None,
            task=str(a["task"]),
        )

    def to_frame(self, features: dict) -> dict:
        """A LeRobot frame (`add_frame` input) for a dataset with these `features`."""
        action = np.asarray(self.action, dtype=np.float32).reshape(-1)
        if action.shape != (len(ACTION_NAMES),):
            raise ValueError(f"A grasp action has {len(ACTION_NAMES)} values {ACTION_NAMES}, got shape {action.shape}")
        H, W = features[OBS_HEIGHT]["shape"][1:]
        if self.maps.height.shape != (H, W):
            raise ValueError(f"Maps of shape {self.maps.height.shape}, the dataset stores ({H}, {W})")
        frame = {
            OBS_COLOR: np.asarray(self.maps.color, dtype=np.uint8),
            OBS_HEIGHT: np.asarray(self.maps.height, dtype=np.float32)[None],
            OBS_MASK: np.asarray(self.maps.mask, dtype=np.float32)[None],
            ACTION: action,
            REWARD: np.array([1.0 if self.success else 0.0], dtype=np.float32),
            DONE: np.array([bool(self.done)]),
            GRASP_PIXEL: np.asarray(self.pixel, dtype=np.int64).reshape(2),
            GRASP_Q: np.array([self.q], dtype=np.float32),
            GRASP_UNCERTAINTY: np.array([self.uncertainty], dtype=np.float32),
            GRASP_UCB_RATIO: np.array([self.ucb_ratio], dtype=np.float32),
            GRASP_EXPLORE: np.array([bool(self.explore)]),
            GRASP_POLICY_STEP: np.array([int(self.policy_step)], dtype=np.int64),
            GRASP_ERROR: np.array([bool(self.error)]),
            GRASP_OBJECTS_REMAINING: np.array([int(self.objects_remaining)], dtype=np.int64),
            SCENE_SEED if SCENE_SEED in features or LEGACY_SCENE_SEED not in features else LEGACY_SCENE_SEED: np.array(
                [int(self.scene_seed)], dtype=np.int64
            ),
            "task": self.task,
        }
        if RAW_COLOR in features:
            if self.raw_color is None or self.raw_depth is None:
                raise ValueError("This dataset stores raw camera frames: give raw_color and raw_depth")
            frame[RAW_COLOR] = np.asarray(self.raw_color, dtype=np.uint8)
            frame[RAW_DEPTH] = np.asarray(self.raw_depth, dtype=np.float32)
        return frame


@dataclass
class _OpenEpisode:
    index: int  # the dataset episode index this bin becomes
    directory: Path
    attempts: list[GraspAttempt] = field(default_factory=list)


class GraspEpisodeWriter:
    """Append grasp attempts to a LeRobotDataset of grasp episodes, crash-safely.

    writer = GraspEpisodeWriter(root, repo_id, grid_shape=(96, 128))
    writer.add_attempt(GraspAttempt(...))   # durable when it returns
    writer.end_episode()                    # the bin becomes a LeRobot episode
    writer.close()

    Reopening the same `root` resumes: `writer.pending_attempts` are the attempts of the bin that
    was in flight (already journaled, to be continued or ended), `writer.num_episodes` the bins
    already in the dataset. The journal lives in `<root>.journal/`, outside the dataset folder, so
    `push_to_hub` never uploads it.
    """

    def __init__(
        self,
        root: str | Path,
        repo_id: str = "local/uncgrasp_grasp_episodes",
        grid_shape: tuple[int, int] | None = None,
        camera_shape: tuple[int, int] | None = None,
        robot_type: str = "franka_suction_cell",
    ):
        self.root = Path(root)
        self.repo_id = repo_id
        self.robot_type = robot_type
        self.journal_dir = self.root.parent / f"{self.root.name}.journal"
        self._transaction = FoldTransaction(self.root, self.journal_dir, "fold_in_progress.json")
        self.journal_dir.mkdir(parents=True, exist_ok=True)
        self._transaction.rollback_if_interrupted()
        if (self.root / "meta" / "info.json").exists():
            info = json.loads((self.root / "meta" / "info.json").read_text())
            self.features = {k: _shape_to_tuple(v) for k, v in info["features"].items()}
            self._num_episodes = int(info["total_episodes"])
            self._num_frames = int(info["total_frames"])
            stored_shape = tuple(self.features[OBS_HEIGHT]["shape"][1:])
            if grid_shape is not None and tuple(grid_shape) != stored_shape:
                raise ValueError(f"Dataset at {self.root} stores maps of {stored_shape}, asked for {tuple(grid_shape)}")
            if camera_shape is not None and RAW_COLOR not in self.features:
                raise ValueError(f"Dataset at {self.root} was created without raw camera frames")
        else:
            if grid_shape is None:  # nothing committed yet: the journal of the first bin tells the shapes
                grid_shape, camera_shape = self._shapes_from_journal()
            if grid_shape is None:
                raise ValueError(f"No dataset at {self.root}: give grid_shape to create one")
            self.features = grasp_episode_features(grid_shape, camera_shape)
            self._num_episodes = 0
            self._num_frames = 0
        self._open: _OpenEpisode | None = None
        self._load_journal()

    # -- public API -------------------------------------------------------------------------

    @property
    def num_episodes(self) -> int:
        """Bins committed to the dataset."""
        return self._num_episodes

    @property
    def num_frames(self) -> int:
        """Attempts committed to the dataset (not counting the bin in flight)."""
        return self._num_frames

    @property
    def pending_attempts(self) -> list[GraspAttempt]:
        """Attempts of the bin in flight, journaled but not yet in the dataset."""
        return list(self._open.attempts) if self._open else []

    @property
    def num_attempts(self) -> int:
        return self._num_frames + len(self.pending_attempts)

    def add_attempt(self, attempt: GraspAttempt) -> int:
        """Journal one attempt (durable on return); returns its index within the bin."""
        attempt.to_frame(self.features)  # validate before anything touches the disk
        if self._open is None:
            directory = self.journal_dir / f"episode_{self._num_episodes:06d}"
            directory.mkdir(parents=True, exist_ok=True)
            self._open = _OpenEpisode(index=self._num_episodes, directory=directory)
        i = len(self._open.attempts)
        arrays = attempt.to_arrays()
        atomic_write(self._open.directory / f"attempt_{i:04d}.npz", lambda f: np.savez(f, **arrays))
        self._open.attempts.append(attempt)
        return i

    def end_episode(self) -> int | None:
        """Fold the bin in flight into the dataset; returns its episode index (None if empty)."""
        if self._open is None or not self._open.attempts:
            return None
        ep = self._open
        attempts = list(ep.attempts)
        attempts[-1].done = True
        self._fold(attempts)
        shutil.rmtree(ep.directory, ignore_errors=True)
        self._open = None
        return ep.index

    def close(self) -> None:
        """Nothing stays open between calls; kept so the writer reads like a file."""

    def iter_committed(self) -> Iterator[dict]:
        """Committed frames, read back from the dataset as LeRobot returns them (tensors)."""
        if self._num_episodes == 0:
            return iter(())
        ds = self.open_dataset()
        return (ds[i] for i in range(len(ds)))

    def open_dataset(self):
        """The committed dataset, read-only (a LeRobotDataset)."""
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        return LeRobotDataset(self.repo_id, root=self.root, video_backend=VIDEO_BACKEND)

    # -- internals -----------------------------------------------------------------------------

    def _load_journal(self) -> None:
        for directory in sorted(self.journal_dir.glob("episode_*")):
            index = int(directory.name.split("_")[1])
            if index < self._num_episodes:  # committed before the journal could be removed
                shutil.rmtree(directory, ignore_errors=True)
                continue
            if self._open is not None:
                raise RuntimeError(f"Two open bins in the journal {self.journal_dir}: {self._open.index} and {index}")
            for tmp in directory.glob("*.tmp"):  # an attempt killed mid-write never happened
                tmp.unlink()
            attempts = []
            for k, path in enumerate(sorted(directory.glob("attempt_*.npz"))):
                if path.name != f"attempt_{k:04d}.npz":
                    raise RuntimeError(f"Journal {directory} has a gap before {path.name}")
                with np.load(path, allow_pickle=False) as a:
                    attempts.append(GraspAttempt.from_arrays(a))
            self._open = _OpenEpisode(index=index, directory=directory, attempts=attempts)
            if attempts:
                logger.info("Resuming bin %d with %d journaled attempts", index, len(attempts))

    def _shapes_from_journal(self) -> tuple[tuple[int, int] | None, tuple[int, int] | None]:
        for path in sorted(self.journal_dir.glob("episode_*/attempt_*.npz")):
            with np.load(path, allow_pickle=False) as a:
                camera = tuple(a["raw_color"].shape[:2]) if "raw_color" in a else None
                return tuple(a["height"].shape), camera
        return None, None

    def _fold(self, attempts: list[GraspAttempt]) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        existed = self._transaction.begin()

        if existed:
            ds = LeRobotDataset.resume(self.repo_id, root=self.root, video_backend=VIDEO_BACKEND)
        else:
            if self.root.exists():
                shutil.rmtree(self.root)
            ds = LeRobotDataset.create(
                self.repo_id,
                fps=EPISODE_FPS,
                features=self.features,
                root=self.root,
                robot_type=self.robot_type,
                use_videos=False,
                metadata_buffer_size=1,
                video_backend=VIDEO_BACKEND,
            )
        frames = [attempt.to_frame(self.features) for attempt in attempts]
        for frame in frames:
            ds.add_frame(frame)
        with per_channel_map_stats(ds, lambda: frames):
            ds.save_episode()
        ds.finalize()
        self._transaction.commit()
        self._num_episodes += 1
        self._num_frames += len(attempts)



def _shape_to_tuple(ft: dict) -> dict:
    ft = dict(ft)
    if "shape" in ft:
        ft["shape"] = tuple(ft["shape"])
    return ft


def load_grasp_attempts(root: str | Path) -> list[GraspAttempt]:
    """Every attempt under `root`, committed (read from the dataset) and in flight (the journal),
    in recording order. Maps come back exactly as written (height in metres)."""
    return read_attempts(GraspEpisodeWriter(root))


def read_attempts(writer: GraspEpisodeWriter) -> list[GraspAttempt]:
    """Every attempt a writer holds: its committed dataset, then its bin in flight.

    The committed maps are read as stored (color the uint8 PNG (H, W, 3), height and mask (1, H, W)),
    not as LeRobot's float (3, H, W) items, so they come back exactly and without a layout round trip."""
    attempts = []
    if writer.num_episodes:
        ds = writer.open_dataset()
        table = ds.hf_dataset.with_format("numpy")[:]
        n = len(table[ACTION])
        tasks = ds.meta.tasks.index.tolist() if hasattr(ds.meta.tasks, "index") else None

        def column(key: str) -> np.ndarray:  # a (1,)-shaped feature, one value per frame
            return np.asarray(table[key]).reshape(n, -1)[:, 0]

        reward, done, q, uncertainty = column(REWARD), column(DONE), column(GRASP_Q), column(GRASP_UNCERTAINTY)
        ucb_ratio, explore, step, error = (column(k) for k in (GRASP_UCB_RATIO, GRASP_EXPLORE, GRASP_POLICY_STEP, GRASP_ERROR))
        remaining, task_index = column(GRASP_OBJECTS_REMAINING), column("task_index")
        seed = column(SCENE_SEED if SCENE_SEED in table else LEGACY_SCENE_SEED)
        for i in range(n):
            attempts.append(
                GraspAttempt(
                    maps=TopDownMaps(color=table[OBS_COLOR][i], height=table[OBS_HEIGHT][i, 0], mask=table[OBS_MASK][i, 0] > 0.5),
                    action=table[ACTION][i],
                    success=bool(reward[i] > 0.5),
                    pixel=table[GRASP_PIXEL][i],
                    q=float(q[i]),
                    uncertainty=float(uncertainty[i]),
                    ucb_ratio=float(ucb_ratio[i]),
                    explore=bool(explore[i]),
                    policy_step=int(step[i]),
                    error=bool(error[i]),
                    objects_remaining=int(remaining[i]),
                    done=bool(done[i]),
                    scene_seed=int(seed[i]),
                    task=tasks[int(task_index[i])] if tasks is not None else DEFAULT_TASK,
                )
            )
    attempts.extend(writer.pending_attempts)
    return attempts
