"""Paired difference of two evaluations on the same scenes: per scene, success (and clearing) of A minus B,
mean and 95 % CI (Student t) over the scenes they share. Same scenes, so the scene-to-scene spread that
widens each run's own interval cancels. EVAL_A may name several runs (comma-separated, e.g. three seeds):
then each is paired with EVAL_B and the differences pool over runs x scenes.

    .venv/bin/python docs/results/online96/paired.py EVAL_A[,EVAL_A2,...] EVAL_B
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "twin"))
from run_scenes import saved_episodes  # noqa: E402

from lerobot_uncgrasp.eval.metrics import ci95  # noqa: E402


def main(a: str, b: str) -> None:
    eb = saved_episodes(b)
    pairs = [(ea[s], eb[s]) for ea in map(saved_episodes, a.split(",")) for s in sorted(set(ea) & set(eb))]
    for name in ("grasp_success_rate", "clearing_rate"):
        d = [getattr(x, name) - getattr(y, name) for x, y in pairs]
        print(f"{name}: {100 * sum(d) / len(d):+.1f} ± {100 * ci95(d):.1f} points over {len(pairs)} runs x scenes")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
