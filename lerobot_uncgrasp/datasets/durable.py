"""Crash-safety for the dataset writers: atomic files and all-or-nothing folds into a LeRobotDataset.

LeRobot's v3 writer keeps parquet footers open and buffers metadata until `finalize()`, so a
killed process can lose or corrupt episodes. Both of our writers (pretraining scenes and grasp
episodes) journal their frames first and fold them into the dataset inside a `FoldTransaction`.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from collections.abc import Callable
from pathlib import Path

logger = logging.getLogger(__name__)


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, write: Callable) -> None:
    """Write `path` through a temporary file, fsync, rename: readers see all of it or none."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)


def atomic_write_json(path: Path, obj) -> None:
    atomic_write(path, lambda f: f.write(json.dumps(obj, indent=2).encode()))


class FoldTransaction:
    """Fold journaled frames into the dataset at `root` so that a crash leaves it as it was.

    `begin()` backs up `meta/` and records the files present, under a marker in `journal_dir`;
    `commit()` removes the marker and the backup; `rollback_if_interrupted()` (call it on open)
    finds a marker left by a crash, restores `meta/` and deletes the files the fold had added.
    """

    def __init__(self, root: Path, journal_dir: Path, marker_name: str = "fold_in_progress.json"):
        self.root, self.journal_dir = Path(root), Path(journal_dir)
        self.marker = self.journal_dir / marker_name
        self.backup = self.journal_dir / "meta_backup"

    def begin(self) -> bool:
        """Start a fold; returns whether the dataset already existed."""
        existed = (self.root / "meta" / "info.json").exists()
        shutil.rmtree(self.backup, ignore_errors=True)
        if existed:
            shutil.copytree(self.root / "meta", self.backup)
        files = sorted(str(p.relative_to(self.root)) for p in self.root.rglob("*") if p.is_file()) if existed else []
        atomic_write_json(self.marker, {"existed": existed, "files": files})
        return existed

    def commit(self) -> None:
        self.marker.unlink()
        fsync_dir(self.journal_dir)
        shutil.rmtree(self.backup, ignore_errors=True)

    def rollback_if_interrupted(self) -> None:
        if not self.marker.exists():
            return
        state = json.loads(self.marker.read_text())
        logger.warning("Rolling back an interrupted fold into %s", self.root)
        if not state["existed"]:
            shutil.rmtree(self.root, ignore_errors=True)
        else:
            keep = set(state["files"])
            shutil.rmtree(self.root / "meta", ignore_errors=True)
            shutil.copytree(self.backup, self.root / "meta")
            for p in sorted(self.root.rglob("*"), reverse=True):
                rel = str(p.relative_to(self.root))
                if p.is_file() and rel not in keep and not rel.startswith("meta/"):
                    p.unlink()
                elif p.is_dir() and not any(p.iterdir()):
                    p.rmdir()
        shutil.rmtree(self.backup, ignore_errors=True)
        self.marker.unlink()
