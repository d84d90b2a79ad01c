"""Success and clearing with 95 % CIs, one pair of bars per evaluation (docs/results/held_out_60).

    .venv/bin/python docs/results/held_out_60/plot_headline.py OUT.png "NAME=FOLDER" ["NAME=FOLDER" ...]
"""

import json
import sys
from pathlib import Path

from lerobot_uncgrasp.eval.plots import plot_bars


def main(out: str, *runs: str) -> None:
    results = {}
    for run in runs:
        name, _, folder = run.partition("=")
        if (Path(folder) / "metrics.json").exists():
            results[name] = json.loads((Path(folder) / "metrics.json").read_text())
    plot_bars(Path(out), results, "60 held-out hard bins: mean and 95 % CI over runs x scenes", error="ci95")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
