"""Plot of the trunk sweep (sweep.jsonl, from docs/results/offline_fit/sweep.py): the pick's label Q / the best, by step.

    .venv/bin/python docs/results/trunk/plot_sweep.py docs/results/trunk/sweep.jsonl docs/results/trunk/sweep.png
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(jsonl: str, png: str) -> None:
    runs: dict[str, list[dict]] = defaultdict(list)
    for line in open(jsonl):
        row = json.loads(line)
        runs[row["name"]].append(row)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, split in zip(axes, ("held_regular", "held_hard"), strict=True):
        for name, rows in runs.items():
            ax.plot([r["step"] for r in rows], [r[split]["pick"] for r in rows], marker="o", label=name)
        ax.set_title(f"{split.replace('_', '-out ')} scenes")
        ax.set_xlabel("training step (one agent, batch 12)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("label Q at the greedy pick / best label Q")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(png, dpi=120)


if __name__ == "__main__":
    main(*sys.argv[1:3])
