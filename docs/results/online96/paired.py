"""Paired difference of two evaluations on the same scenes: per scene, success (and clearing) of A minus B,
mean and 95 % CI (Student t) over the scenes they share. Same scenes, so the scene-to-scene spread that
widens each run's own interval cancels. EVAL_A may name several runs (comma-separated, e.g. three seeds):
then each is paired with EVAL_B and the differences pool over runs x scenes. When EVAL_B names several runs
too (two methods, several seeds each), each scene's mean over A's runs is paired with its mean over B's:
one difference per scene.

    .venv/bin/python docs/results/online96/paired.py EVAL_A[,EVAL_A2,...] EVAL_B[,EVAL_B2,...]
"""

from __future__ import annotations

import sys

from lerobot_uncgrasp.eval.metrics import ci95, saved_episodes

METRICS = ("grasp_success_rate", "clearing_rate")


def scene_means(runs: list[dict], scenes: list, name: str) -> list[float]:
    return [sum(getattr(r[s], name) for r in runs) / len(runs) for s in scenes]


def main(a: str, b: str) -> None:
    runs_a, runs_b = [saved_episodes(f) for f in a.split(",")], [saved_episodes(f) for f in b.split(",")]
    for folder, episodes in zip(a.split(",") + b.split(","), runs_a + runs_b, strict=True):
        if not episodes:
            sys.exit(f"{folder!r} holds no evaluation (neither episodes/*.pkl nor a metrics.json with per_episode rows)")
    for name in METRICS:
        if len(runs_b) == 1:
            d = [getattr(ea[s], name) - getattr(runs_b[0][s], name) for ea in runs_a for s in sorted(set(ea) & set(runs_b[0]))]
            unit = "runs x scenes"
        else:
            scenes = sorted(set.intersection(*(set(r) for r in runs_a + runs_b)))
            d = [x - y for x, y in zip(scene_means(runs_a, scenes, name), scene_means(runs_b, scenes, name), strict=True)]
            unit = f"scenes (means of {len(runs_a)} against {len(runs_b)} runs)"
        if not d:
            sys.exit(f"{a} and {b} share no scene")
        print(f"{name}: {100 * sum(d) / len(d):+.1f} ± {100 * ci95(d):.1f} points over {len(d)} {unit}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
