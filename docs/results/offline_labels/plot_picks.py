"""The figure of docs/results/offline_labels/report.md from pick_outcomes.py's attempt logs.

    .venv/bin/python docs/results/offline_labels/plot_picks.py OUT.png NAME=ATTEMPTS.jsonl [NAME=ATTEMPTS.jsonl ...]

Left: the share of attempts and their success by where they land against the episode's earlier failures.
Right: success by the policy's Q at the pick (is its Q calibrated where it grasps?).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PLACES = (("≤ 1 cup radius\nof a failure", lambda r: r["near_failure"]),
          ("1-3 cup radii", lambda r: not r["near_failure"] and r["near_failure_3"]),
          ("farther", lambda r: not r["near_failure_3"]))
Q_BINS = ((-9, 0.2), (0.2, 0.4), (0.4, 0.6), (0.6, 9))


def main(out: str, *named: str) -> None:
    runs = {n: [json.loads(line) for line in Path(p).read_text().splitlines()] for n, p in (s.split("=", 1) for s in named)}
    fig, (ax_place, ax_q) = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / len(runs)
    for i, (name, rows) in enumerate(runs.items()):
        for j, (_, where) in enumerate(PLACES):
            sel = [r["success"] for r in rows if where(r)]
            x = j + (i - (len(runs) - 1) / 2) * width
            ax_place.bar(x, len(sel) / len(rows), width, color=f"C{i}", alpha=0.35)
            ax_place.bar(x, sum(sel) / len(rows), width, color=f"C{i}", label=name if j == 0 else None)
        centres, rates, counts = [], [], []
        for lo, hi in Q_BINS:
            sel = [r["success"] for r in rows if lo <= r["q"] < hi]
            if sel:
                centres.append(f"[{max(lo, 0):.1f}, {min(hi, 1):.1f})"), rates.append(np.mean(sel)), counts.append(len(sel))
        xs = np.arange(len(centres)) + (i - (len(runs) - 1) / 2) * width
        ax_q.bar(xs, rates, width, color=f"C{i}", label=name)
        for x, rate, n in zip(xs, rates, counts, strict=True):
            ax_q.text(x, rate + 0.01, str(n), ha="center", fontsize=7)
    ax_place.set_xticks(range(len(PLACES)), [p for p, _ in PLACES])
    ax_place.set_ylabel("share of the attempts (light) / held (dark)")
    ax_place.set_title("where the attempts land")
    ax_place.legend()
    ax_q.set_xticks(range(len(Q_BINS)), centres if len(centres) == len(Q_BINS) else [f"{b}" for b in Q_BINS])
    ax_q.set_xlabel("the policy's Q at the pick (attempts above the bars)")
    ax_q.set_ylabel("success")
    ax_q.set_title("success by the critic's own estimate")
    ax_q.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
