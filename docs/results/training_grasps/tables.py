"""Tables and a plot of what online runs' training grasps were aimed at, from replay.py's files.

    .venv/bin/python docs/results/training_grasps/tables.py OUT_DIR LABEL=REPLAY.json [LABEL=REPLAY.json ...]

Writes OUT_DIR/tables.md (per run: grasps per target class and their held share; the grasps at no object, their Q,
UCB bonus and what was left in the bin; the share a `min_explore_score` threshold would have stopped) and
OUT_DIR/classes.png (per run, the share of training grasps per target class, early and late).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

CLASSES = ("irregular", "curved", "transparent", "none")
THRESHOLDS = (0.05, 0.1, 0.15)


def load(spec: str) -> tuple[str, list[dict]]:
    label, path = spec.split("=", 1)
    data = json.loads(Path(path).read_text())
    if data["agree"] != data["grasps"]:
        print(f"warning: {label}: {data['grasps'] - data['agree']} replayed outcomes differ from the recorded", file=sys.stderr)
    return label, data["rows"]


def class_table(runs: list[tuple[str, list[dict]]]) -> list[str]:
    out = ["| run | grasps | held [%] | " + " | ".join(f"{c}: grasps (held %)" for c in CLASSES) + " |",
           "| --- | --- | --- | " + " | ".join("---" for _ in CLASSES) + " |"]
    for label, rows in runs:
        cells = []
        for c in CLASSES:
            sel = [r for r in rows if r["class"] == c]
            cells.append(f"{len(sel)} ({100 * np.mean([r['held'] for r in sel]):.0f})" if sel else "0")
        out.append(f"| {label} | {len(rows)} | {100 * np.mean([r['held'] for r in rows]):.1f} | " + " | ".join(cells) + " |")
    return out


def nothing_table(runs: list[tuple[str, list[dict]]]) -> list[str]:
    out = ["| run | at no object: grasps [%] | first / second half | mean Q | mean bonus | attempt of the bin (median) "
           "| only clear objects left [%] | clear objects among those left [%] | longest streak |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, rows in runs:
        n = len(rows)
        none = [r for r in rows if r["class"] == "none"]
        if not none:
            out.append(f"| {label} | 0 | | | | | | | |")
            continue
        halves = [sum(r["class"] == "none" for r in part) for part in (rows[: n // 2], rows[n // 2:])]
        only_clear = np.mean([set(r["left"]) == {"transparent"} for r in none])
        clear_share = np.mean([r["left"].get("transparent", 0) / max(1, sum(r["left"].values())) for r in none])
        streak = best = 0
        for r in rows:
            streak = streak + 1 if r["class"] == "none" else 0
            best = max(best, streak)
        out.append(f"| {label} | {len(none)} ({100 * len(none) / n:.1f}) | {halves[0]} / {halves[1]} "
                   f"| {np.mean([r['q'] for r in none]):.3f} | {np.nanmean([r['bonus'] for r in none]):.4f} "
                   f"| {np.median([r['attempt'] for r in none]):.0f} | {100 * only_clear:.0f} | {100 * clear_share:.0f} | {best} |")
    return out


def threshold_table(runs: list[tuple[str, list[dict]]]) -> list[str]:
    out = ["| run | " + " | ".join(f"score < {t:g}: stopped (at no object) / object grasps held" for t in THRESHOLDS) + " |",
           "| --- | " + " | ".join("---" for _ in THRESHOLDS) + " |"]
    for label, rows in runs:
        score = np.array([r["q"] + (0.0 if np.isnan(r["bonus"]) else r["bonus"]) for r in rows])
        cells = []
        for t in THRESHOLDS:
            low = [r for r, s in zip(rows, score, strict=True) if s < t]
            objects = [r for r in low if r["class"] != "none"]
            cells.append(f"{len(low)} ({sum(r['class'] == 'none' for r in low)}) / {int(sum(r['held'] for r in objects))} of {len(objects)}")
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return out


def plot(path: Path, runs: list[tuple[str, list[dict]]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"irregular": "#8c564b", "curved": "#2ca02c", "transparent": "#17becf", "none": "#d62728"}
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(runs) + 2), 4.2))
    labels = []
    for i, (label, rows) in enumerate(runs):
        n = len(rows)
        for j, part in enumerate((rows[: n // 2], rows[n // 2:])):
            bottom = 0.0
            for c in CLASSES:
                share = sum(r["class"] == c for r in part) / max(1, len(part))
                ax.bar(2.6 * i + j, share, bottom=bottom, color=colours[c], width=0.9,
                       label=c if (i, j) == (0, 0) else None)
                bottom += share
        labels.append((2.6 * i + 0.5, label))
    ax.set_xticks([x for x, _ in labels], [lab for _, lab in labels], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("share of the training grasps (first | second 250)")
    ax.set_title("What the training grasps were aimed at (replayed on the twin)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(out_dir: str, *specs: str) -> None:
    runs = [load(s) for s in specs]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# Training grasps by target class (docs/results/training_grasps/tables.py)", "",
             "## What each run's grasps were aimed at", "", *class_table(runs), "",
             "## The grasps aimed at no object", "", *nothing_table(runs), "",
             "## What a min_explore_score would have stopped (score = Q + the UCB bonus at the chosen pixel)", "",
             *threshold_table(runs), ""]
    (out / "tables.md").write_text("\n".join(lines))
    plot(out / "classes.png", runs)
    print("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
