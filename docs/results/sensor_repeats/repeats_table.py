"""One checkpoint's evaluation repeats side by side: how far camera noise alone moves its score on the same bins.

    .venv/bin/python docs/results/sensor_repeats/repeats_table.py LABEL=EVAL_R0,EVAL_R1[,...] [LABEL=...]
    .venv/bin/python docs/results/sensor_repeats/repeats_table.py --methods LABEL=RUN1_R0+RUN1_R1,RUN2_R0+RUN2_R1 [...]

Each EVAL is a `docs/results/twin/run_scenes.py --repeat R` folder (or the metrics.json a report keeps) of the same
checkpoint on the same scenes. Per row: each repeat's success and clearing over the scenes, their mean, the standard
deviation between repeats, and the paired difference of the second repeat against the first with its 95 % CI over
the scenes: what a comparison of two identical policies reads when each is evaluated once. With --methods, one row
per method: mean and 95 % CI over its runs x repeats x scenes, and over its runs (each run's mean over its repeats).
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


def methods(*specs: str) -> None:
    """LABEL=R0+R1,R0+R1,...: per method its runs (comma-separated), each the `+`-joined folders of its repeats."""
    print("| policy | runs | evaluations | success [%] | clearing [%] | success per run, mean of its repeats [%] "
          "| success over runs [%] | clearing over runs [%] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for spec in specs:
        label, runs = spec.split("=", 1)
        runs = [[saved_episodes(f) for f in run.split("+")] for run in runs.split(",")]
        cells = {}
        for key, _ in METRICS:
            episodes = [getattr(e, key) for run in runs for rep in run for e in rep.values()]
            per_run = [np.mean([getattr(e, key) for rep in run for e in rep.values()]) for run in runs]
            over = f"{100 * np.mean(per_run):.1f}" + (f" ± {100 * ci95(per_run):.1f}" if len(per_run) > 1 else "")
            cells[key] = (f"{100 * np.mean(episodes):.1f} ± {100 * ci95(episodes):.1f}", per_run, over)
        print(f"| {label} | {len(runs)} | {sum(len(r) for r in runs)} | {cells['grasp_success_rate'][0]} | "
              f"{cells['clearing_rate'][0]} | {' / '.join(f'{100 * v:.1f}' for v in cells['grasp_success_rate'][1])} | "
              f"{cells['grasp_success_rate'][2]} | {cells['clearing_rate'][2]} |")


def main(*specs: str) -> None:
    if specs and specs[0] == "--methods":
        return methods(*specs[1:])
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
