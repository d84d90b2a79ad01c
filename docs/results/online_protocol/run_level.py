"""Two methods compared on their runs' means, not their episodes: the seed-to-seed spread of online learning
is shared by all 20 scenes of a run, which a CI over runs x scenes treats as independent. Welch's t interval
of the difference of the mean run success (and clearing), in points.

    .venv/bin/python docs/results/online_protocol/run_level.py EVAL_A1,EVAL_A2,... EVAL_B1,EVAL_B2,...
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from scipy import stats


def run_means(folders: str, name: str) -> list[float]:
    return [100 * json.loads((Path(f) / "metrics.json").read_text())[name] for f in folders.split(",")]


def welch(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Difference of means, its 95 % half-width and Welch's degrees of freedom."""
    va, vb = stats.tvar(a) / len(a), stats.tvar(b) / len(b)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return sum(a) / len(a) - sum(b) / len(b), float(stats.t.ppf(0.975, df) * math.sqrt(va + vb)), df


def main(a: str, b: str) -> None:
    for name in ("grasp_success_rate", "clearing_rate"):
        ra, rb = run_means(a, name), run_means(b, name)
        if min(len(ra), len(rb)) < 2:
            sys.exit("each side needs at least two runs")
        d, half, df = welch(ra, rb)
        print(f"{name}: runs {[round(x, 1) for x in ra]} against {[round(x, 1) for x in rb]}: "
              f"{d:+.1f} ± {half:.1f} points (Welch, {df:.1f} df)")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
