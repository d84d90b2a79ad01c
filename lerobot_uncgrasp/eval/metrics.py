"""The evaluation metrics: grasp success rate and clearing rate, per episode and aggregated.

An episode is one predefined scene (a seed) cleared for at most `max_attempts` grasps.
grasp success rate = successes / attempts; clearing rate = objects removed / objects in the bin.
Aggregates are the mean and standard deviation over episodes (scenes x repeats), with the pooled
counts behind them.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class EpisodeResult:
    scene_seed: int
    repeat: int
    attempts: int = 0
    successes: int = 0
    objects_total: int = 0
    objects_remaining: int = 0
    refused: int = 0
    errors: int = 0
    no_grasp: bool = False  # the policy found nothing to grasp before the bin was clear
    outcomes: list[int] = field(default_factory=list)  # 1/0 per attempt, in order

    @property
    def objects_removed(self) -> int:
        return self.objects_total - self.objects_remaining

    @property
    def grasp_success_rate(self) -> float:
        return self.successes / self.attempts if self.attempts else 0.0

    @property
    def clearing_rate(self) -> float:
        return self.objects_removed / self.objects_total if self.objects_total else float("nan")

    def row(self) -> dict:
        d = asdict(self)
        d.pop("outcomes")
        d.update(objects_removed=self.objects_removed, grasp_success_rate=self.grasp_success_rate, clearing_rate=self.clearing_rate)
        return d


def _mean_std(values: list[float]) -> tuple[float, float]:
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=0))


def aggregate(episodes: list[EpisodeResult]) -> dict:
    """metrics.json's numbers: mean and std over episodes, pooled counts, per-episode rows."""
    if not episodes:
        raise ValueError("No episodes to aggregate")
    gsr, gsr_std = _mean_std([e.grasp_success_rate for e in episodes])
    cr, cr_std = _mean_std([e.clearing_rate for e in episodes])
    attempts = sum(e.attempts for e in episodes)
    successes = sum(e.successes for e in episodes)
    return {
        "grasp_success_rate": gsr,
        "grasp_success_rate_std": gsr_std,
        "clearing_rate": cr,
        "clearing_rate_std": cr_std,
        "pooled_grasp_success_rate": successes / attempts if attempts else 0.0,
        "attempts": attempts,
        "successes": successes,
        "objects_total": sum(e.objects_total for e in episodes),
        "objects_removed": sum(e.objects_removed for e in episodes),
        "refused": sum(e.refused for e in episodes),
        "errors": sum(e.errors for e in episodes),
        "episodes": len(episodes),
        "per_episode": [e.row() for e in episodes],
    }


def write_episodes_csv(path: Path, episodes: list[EpisodeResult], extra: dict | None = None) -> None:
    rows = [{**(extra or {}), **e.row()} for e in episodes]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def write_rows_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
