"""One checkpoint's evaluation repeats side by side: how far camera noise alone moves its score on the same bins.

    .venv/bin/python docs/results/sensor_repeats/repeats_table.py LABEL=EVAL_R0,EVAL_R1[,...] [LABEL=...]

Each EVAL is a `docs/results/twin/run_scenes.py --repeat R` folder (or the metrics.json a report keeps) of the same
checkpoint on the same scenes. Per row: each repeat's success and clearing over the scenes, their mean, the standard
deviation between repeats, and the paired difference of the second repeat against the first with its 95 % CI over
the scenes: what a comparison of two identical policies reads when each is evaluated once.
"""

from __future__ import annotations

import sys

import numpy as np

from lerobot_uncgrasp.eval.metrics import ci95, saved_episodes

METRICS = (("grasp_success_rate", "success"), ("clearing_rate", "clearing"))


def row(label: str, folders: list[str]) -> str:
    repeats = [saved_episodes(f) for f in folders]
    scenes = sorted(set.intersection(*(set(r) for r in repeats)))
    if not scenes:
        sys.exit(f"{label}: the folders share no scene")
    cells = []
    for key, _ in METRICS:
        scores = [np.mean([getattr(r[s], key) for s in scenes]) for r in repeats]
        d = [getattr(repeats[1][s], key) - getattr(repeats[0][s], key) for s in scenes] if len(repeats) > 1 else []
        paired = f"{100 * np.mean(d):+.1f} ± {100 * ci95(d):.1f}" if d else ""
        spread = f"{100 * np.std(scores, ddof=1):.1f}" if len(scores) > 1 else ""
        cells += [" / ".join(f"{100 * v:.1f}" for v in scores), f"{100 * np.mean(scores):.1f}", spread, paired]
    return f"| {label} | {len(repeats)} | {len(scenes)} | " + " | ".join(cells) + " |"


def main(*specs: str) -> None:
    head = ["policy", "repeats", "scenes"]
    for _, name in METRICS:
        head += [f"{name} per repeat [%]", f"{name}, mean [%]", f"{name}, SD over repeats [points]",
                 f"{name}, repeat 1 − repeat 0 [points]"]
    print("| " + " | ".join(head) + " |")
    print("| " + " | ".join("---" for _ in head) + " |")
    for spec in specs:
        label, folders = spec.split("=", 1)
        print(row(label, folders.split(",")))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(*sys.argv[1:])
