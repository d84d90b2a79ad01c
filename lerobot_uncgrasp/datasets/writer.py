"""A crash-safe, resumable writer for datasets of one-frame episodes (one scene = one episode).

LeRobot's v3 writer keeps parquet footers open and buffers metadata until `finalize()`, so a
process killed mid-run would lose (or corrupt) everything since the last finalize. Here every
finished scene is first written to a journal next to the dataset (one atomically renamed `.npz`
per scene, durable when `add` returns), and journaled scenes are folded into the dataset in small
transactions (create or resume, add, save, finalize; `meta/` backed up first and restored if a
crash interrupts the fold). Reopening rolls back a half-done fold and drops journal entries that
were already committed, so a rerun neither loses nor duplicates a scene.

Dense float maps (features with two or more dimensions) get per-channel statistics, like
LeRobot's images, instead of LeRobot's per-element ones: a (1, 96, 128) map would otherwise cost
about 1 MB of metadata per episode, and per-pixel normalisation of a height map makes no sense.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lerobot_uncgrasp.constants import VIDEO_BACKEND
from lerobot_uncgrasp.datasets.durable import FoldTransaction, atomic_write
from lerobot_uncgrasp.datasets.lerobot_adapter import per_channel_map_stats

logger = logging.getLogger(__name__)

TASK_KEY = "task"


class SceneDatasetWriter:
    """Append scenes (one frame each) to a LeRobotDataset, crash-safely and resumably.

    writer = SceneDatasetWriter(root, repo_id, features)
    for i in range(writer.num_committed, n):
        if not writer.is_journaled(i):
            writer.add(i, frame)          # durable when it returns
        if ...: writer.commit()           # fold journaled scenes into the dataset
    writer.commit()

    Scene i becomes episode i. The journal lives in `<root>.journal/`, outside the dataset folder,
    so `push_to_hub` never uploads it. `on_commit(dataset_root)` runs inside each fold's
    transaction (write extra metadata files there).
    """

    def __init__(
        self,
        root: str | Path,
        repo_id: str,
        features: dict,
        fps: int = 1,
        robot_type: str | None = None,
        on_commit: Callable[[Path], None] | None = None,
    ):
        self.root = Path(root)
        self.repo_id = repo_id
        self.features = features
        self.fps = fps
        self.robot_type = robot_type
        self.on_commit = on_commit
        self.journal_dir = self.root.parent / f"{self.root.name}.journal"
        self._transaction = FoldTransaction(self.root, self.journal_dir, "commit_in_progress.json")
        self.journal_dir.mkdir(parents=True, exist_ok=True)
        self._transaction.rollback_if_interrupted()
        info_path = self.root / "meta" / "info.json"
        if info_path.exists():
            info = json.loads(info_path.read_text())
            stored = {k: (v["dtype"], tuple(v["shape"])) for k, v in info["features"].items() if k in features}
            wanted = {k: (v["dtype"], tuple(v["shape"])) for k, v in features.items()}
            if stored != wanted:
                raise ValueError(
                    f"The dataset at {self.root} has features {stored}, this run writes {wanted}: "
                    "use another --root or the settings it was made with"
                )
            self._num_committed = int(info["total_episodes"])
        else:
            if self.root.exists() and any(self.root.iterdir()):
                raise FileExistsError(f"{self.root} exists and is not a LeRobot dataset; refusing to write into it")
            self._num_committed = 0
        for tmp in self.journal_dir.glob("*.tmp"):  # a scene killed mid-write never happened
            tmp.unlink()
        for index in self.journaled_indices():
            if index < self._num_committed:  # committed before its journal entry could be removed
                self._journal_path(index).unlink()

    # -- public API -----------------------------------------------------------------------------

    @property
    def num_committed(self) -> int:
        """Scenes (episodes) in the dataset."""
        return self._num_committed

    def journaled_indices(self) -> list[int]:
        return sorted(int(p.stem.split("_")[1]) for p in self.journal_dir.glob("scene_*.npz"))

    def is_done(self, index: int) -> bool:
        """Whether scene `index` is committed or journaled (a rerun skips it)."""
        return index < self._num_committed or self._journal_path(index).exists()

    def add(self, index: int, frame: dict) -> None:
        """Journal scene `index` (a LeRobot frame: arrays per feature, plus `task`)."""
        missing = set(self.features) - set(frame)
        if missing:
            raise KeyError(f"Scene {index} lacks features {sorted(missing)}")
        for key, ft in self.features.items():
            shape = tuple(np.shape(frame[key]))
            if shape != tuple(ft["shape"]):
                raise ValueError(f"Scene {index}: {key} has shape {shape}, the dataset stores {tuple(ft['shape'])}")
        arrays = {k: np.asarray(frame[k]) for k in self.features}
        arrays[TASK_KEY] = np.asarray(str(frame.get(TASK_KEY, "")))
        atomic_write(self._journal_path(index), lambda f: np.savez(f, **arrays))

    def commit(self) -> int:
        """Fold the journaled scenes that follow the dataset's last episode into it; returns how many.

        A gap (scene k journaled but k-1 missing) stops the fold at the gap: episodes stay in
        scene order.
        """
        todo = []
        for index in self.journaled_indices():
            if index != self._num_committed + len(todo):
                break
            todo.append(index)
        if not todo:
            return 0
        self._fold(todo)
        for index in todo:
            self._journal_path(index).unlink()
        return len(todo)

    def open_dataset(self):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        return LeRobotDataset(self.repo_id, root=self.root, video_backend=VIDEO_BACKEND)

    # -- internals ------------------------------------------------------------------------------

    def _journal_path(self, index: int) -> Path:
        return self.journal_dir / f"scene_{index:06d}.npz"

    def _load_frame(self, index: int) -> dict:
        with np.load(self._journal_path(index), allow_pickle=False) as a:
            frame = {k: a[k] for k in self.features}
            frame[TASK_KEY] = str(a[TASK_KEY])
        return frame

    def _fold(self, indices: list[int]) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        existed = self._transaction.begin()

        if existed:
            ds = LeRobotDataset.resume(self.repo_id, root=self.root, video_backend=VIDEO_BACKEND)
        else:
            if self.root.exists():
                self.root.rmdir()  # empty (checked on open); LeRobot wants to create it
            ds = LeRobotDataset.create(
                self.repo_id, fps=self.fps, features=self.features, root=self.root,
                robot_type=self.robot_type, use_videos=False, metadata_buffer_size=1, video_backend=VIDEO_BACKEND,
            )
        for index in indices:
            frame = self._load_frame(index)
            ds.add_frame(frame)
            with per_channel_map_stats(ds, lambda frame=frame: [frame]):
                ds.save_episode()
        ds.finalize()
        if self.on_commit is not None:
            self.on_commit(self.root)
        self._transaction.commit()
        self._num_committed += len(indices)
