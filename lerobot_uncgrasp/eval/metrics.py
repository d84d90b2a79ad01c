"""The evaluation metrics: grasp success rate and clearing rate, per episode and aggregated.

An episode is one predefined scene (a seed) cleared for at most `max_attempts` grasps.
grasp success rate = successes / attempts; clearing rate = objects picked / objects in the bin once
the scene settled (objects that fell out while settling, or were knocked out, are not cleared).
Aggregates are the mean, standard deviation and 95 % confidence half-width (Student t) over episodes
(scenes x repeats, as the protocol pools run seeds x scenes), with the pooled counts behind them; `per_class` splits success and removal by
object class (regular, transparent, curved, irregular) where the env reports it (the twin), and
`calibration` compares the oracle's predicted hold with the outcome where a grasper predicts one.
"""

from __future__ import annotations

import csv
import json
import math
import pickle
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import SimpleNamespace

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
    objects_picked: int | None = None  # carried out by held grasps (None: the env does not say; then total - remaining)
    outcomes: list[int] = field(default_factory=list)  # 1/0 per attempt, in order
    attempt_classes: list[str] = field(default_factory=list)  # per attempt: the target's object class ("" unknown)
    # Per attempt: "held", or why it failed (`failure_verdict` of the env's failure_reason; "" unknown).
    attempt_verdicts: list[str] = field(default_factory=list)
    objects_total_by_class: dict[str, int] = field(default_factory=dict)
    objects_picked_by_class: dict[str, int] = field(default_factory=dict)
    # Per attempt, where the grasper predicts one (the oracle): predicted lift load over the vacuum's
    # capacity (inf: no seal predicted) and whether it predicted a hold.
    predicted_load: list[float] = field(default_factory=list)
    predicted_hold: list[bool] = field(default_factory=list)

    @property
    def objects_removed(self) -> int:
        if self.objects_picked is not None:
            return self.objects_picked
        return self.objects_total - self.objects_remaining

    @property
    def grasp_success_rate(self) -> float:
        return self.successes / self.attempts if self.attempts else 0.0

    @property
    def clearing_rate(self) -> float:
        return self.objects_removed / self.objects_total if self.objects_total else float("nan")

    def row(self) -> dict:
        d = asdict(self)
        for key in ("outcomes", "attempt_classes", "attempt_verdicts", "objects_total_by_class", "objects_picked_by_class", "predicted_load",
                    "predicted_hold"):
            d.pop(key)
        d.update(objects_removed=self.objects_removed, grasp_success_rate=self.grasp_success_rate, clearing_rate=self.clearing_rate)
        return d


def _mean_std(values: list[float]) -> tuple[float, float]:
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=0))


def ci95(values: list[float]) -> float:
    """Half-width of the 95 % confidence interval of the mean (Student t; nan under two values)."""
    from scipy import stats

    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    if v.size < 2:
        return float("nan")
    return float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))


def scene_means(rows: list[dict], key: str) -> dict[int, float]:
    """{scene seed: mean of `key` over its repeats} from a metrics.json's per-episode rows."""
    by: dict[int, list[float]] = {}
    for r in rows:
        if not math.isnan(r[key]):
            by.setdefault(int(r["scene_seed"]), []).append(float(r[key]))
    return {seed: float(np.mean(v)) for seed, v in by.items()}


def paired_difference(before: dict, after: dict, key: str = "grasp_success_rate") -> tuple[float, float, int]:
    """Mean and 95 % CI half-width of `after - before` over the scenes both evaluations ran, each scene's
    repeats averaged first, from their metrics' `per_episode` rows: (mean, half-width, pairs). Pairing takes
    the scenes' own difficulty out of the comparison; (nan, nan, 0) when no scene pairs."""
    b = scene_means(before.get("per_episode", []), key)
    a = scene_means(after.get("per_episode", []), key)
    diffs = [a[k] - b[k] for k in sorted(b.keys() & a.keys())]
    if not diffs:
        return float("nan"), float("nan"), 0
    return float(np.mean(diffs)), ci95(diffs), len(diffs)


NO_OBJECT = "none"  # the class of attempts aimed at no object (the bin floor, a wall, empty space)


def per_class(episodes: list[EpisodeResult]) -> dict[str, dict]:
    """Success and removal per object class: pooled counts, and mean and 95 % CI over the episodes
    in which the class was attempted (success) or present (clearing). Attempts aimed at no object
    are the class "none"."""
    def cls_of(c: str) -> str:
        return c or NO_OBJECT

    classes = sorted({cls_of(c) for e in episodes for c in e.attempt_classes} | {c for e in episodes for c in e.objects_total_by_class})
    out = {}
    for cls in classes:
        att = [sum(cls_of(c) == cls for c in e.attempt_classes) for e in episodes]
        succ = [sum(o for c, o in zip(e.attempt_classes, e.outcomes, strict=True) if cls_of(c) == cls) for e in episodes]
        total = [e.objects_total_by_class.get(cls, 0) for e in episodes]
        picked = [e.objects_picked_by_class.get(cls, 0) for e in episodes]
        gsr = [s / a for s, a in zip(succ, att, strict=True) if a]
        cr = [p / t for p, t in zip(picked, total, strict=True) if t]
        out[cls] = {
            "attempts": sum(att), "successes": sum(succ), "objects_total": sum(total), "objects_removed": sum(picked),
            "pooled_grasp_success_rate": sum(succ) / sum(att) if sum(att) else float("nan"),
            "grasp_success_rate": _mean_std(gsr)[0], "grasp_success_rate_ci95": ci95(gsr),
            "clearing_rate": _mean_std(cr)[0], "clearing_rate_ci95": ci95(cr),
            "pooled_clearing_rate": sum(picked) / sum(total) if sum(total) else float("nan"),
        }
    return out


HELD = "held"
REFUSED = "refused by the cell"


def failure_verdict(success: bool, reason: str | None) -> str:
    """One attempt's verdict for counting: "held", or the env's failure reason without its figures
    ("approach 36 deg off the surface normal" and "... 41 deg ..." count together, and so do tear-offs
    under any peak load; brackets in words stay: "rim overhangs the surface (an edge or a gap under the
    lip)"; "" unknown)."""
    if success:
        return HELD
    reason = re.sub(r"\s*\([^)]*\d[^)]*\)", "", str(reason or "")).strip()  # the figures in brackets, not the words
    return re.sub(r"approach \d+ deg off", "approach too far off", reason)


def verdicts_by_class(episodes: list[EpisodeResult]) -> dict[str, dict[str, int]] | None:
    """{object class: {verdict: attempts}} over every attempt with a known verdict, most frequent first
    (attempts aimed at no object: class "none"). None when no attempt has one."""
    counts: dict[str, dict[str, int]] = {}
    for e in episodes:
        # getattr: episodes pickled before verdicts were recorded have none.
        for cls, v in zip(e.attempt_classes, getattr(e, "attempt_verdicts", []), strict=False):
            if v:
                by = counts.setdefault(cls or NO_OBJECT, {})
                by[v] = by.get(v, 0) + 1
    if not counts:
        return None
    return {c: dict(sorted(by.items(), key=lambda kv: -kv[1])) for c, by in sorted(counts.items())}


CALIBRATION_BINS = ((0.0, 0.25), (0.25, 0.5), (0.5, 0.75), (0.75, 1.0), (1.0, math.inf))


def calibration(episodes: list[EpisodeResult]) -> dict | None:
    """Predicted hold vs. outcome over every attempt with a prediction: a 2x2 table and the hold
    rate per bin of predicted load (no seal predicted: its own row). None without predictions."""
    rows = [(load, hold, o) for e in episodes for load, hold, o in zip(e.predicted_load, e.predicted_hold, e.outcomes, strict=False)]
    if not rows:
        return None

    def rate(sel):
        return {"attempts": len(sel), "successes": sum(o for *_, o in sel),
                "success_rate": sum(o for *_, o in sel) / len(sel) if sel else float("nan")}

    bins = [{"load_from": lo, "load_to": None if math.isinf(hi) else hi, **rate([r for r in rows if lo <= r[0] < hi])} for lo, hi in CALIBRATION_BINS]
    return {
        "predicted_hold": rate([r for r in rows if r[1]]),
        "predicted_no_hold": rate([r for r in rows if not r[1]]),
        "no_seal_predicted": rate([r for r in rows if math.isinf(r[0])]),
        "by_predicted_load": bins,
    }


def aggregate(episodes: list[EpisodeResult]) -> dict:
    """metrics.json's numbers: mean and std over episodes, pooled counts, per-episode rows."""
    if not episodes:
        raise ValueError("No episodes to aggregate")
    gsr, gsr_std = _mean_std([e.grasp_success_rate for e in episodes])
    cr, cr_std = _mean_std([e.clearing_rate for e in episodes])
    extra = {}
    if any(any(e.attempt_classes) or e.objects_total_by_class for e in episodes):
        extra["per_class"] = per_class(episodes)
    verdicts = verdicts_by_class(episodes)
    if verdicts is not None:
        extra["verdicts_by_class"] = verdicts
    cal = calibration(episodes)
    if cal is not None:
        extra["calibration"] = cal
    attempts = sum(e.attempts for e in episodes)
    successes = sum(e.successes for e in episodes)
    return {
        "grasp_success_rate": gsr,
        "grasp_success_rate_std": gsr_std,
        "clearing_rate": cr,
        "clearing_rate_std": cr_std,
        "grasp_success_rate_ci95": ci95([e.grasp_success_rate for e in episodes]),
        "clearing_rate_ci95": ci95([e.clearing_rate for e in episodes]),
        "pooled_grasp_success_rate": successes / attempts if attempts else 0.0,
        "attempts": attempts,
        "successes": successes,
        "objects_total": sum(e.objects_total for e in episodes),
        "objects_removed": sum(e.objects_removed for e in episodes),
        "refused": sum(e.refused for e in episodes),
        "errors": sum(e.errors for e in episodes),
        "episodes": len(episodes),
        "scenes": len({e.scene_seed for e in episodes}),
        **extra,
        "per_episode": [e.row() for e in episodes],
    }


def saved_episodes(out: Path | str) -> dict[int, object]:
    """The `EpisodeResult`s saved under OUT/episodes/ by `docs/results/twin/run_scenes.py`, by scene seed. A folder with only
    its metrics.json (what the reports keep under docs/results/*/metrics/) gives each scene's row of it instead:
    its counts, success and clearing, enough to pair evaluations (docs/results/online96/paired.py)."""
    found = {int(p.stem): pickle.loads(p.read_bytes()) for p in Path(out, "episodes").glob("*.pkl")}
    metrics = Path(out, "metrics.json")
    if found or not metrics.is_file():
        return found
    rows = json.loads(metrics.read_text()).get("per_episode", [])
    first = min((row.get("repeat", 0) for row in rows), default=0)  # one repeat per scene: the first one kept
    return {int(row["scene_seed"]): SimpleNamespace(**row) for row in rows if row.get("repeat", 0) == first}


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
