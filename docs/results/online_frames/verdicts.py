"""Why grasps fail, per object class, side by side: the `verdicts_by_class` of evaluations' metrics.json.

    .venv/bin/python docs/results/online_frames/verdicts.py NAME=EVAL_DIR [NAME=EVAL_DIR ...]

Prints a Markdown table: per object class and verdict (held, the seal test's reason, a tear-off, ...), the
share of each evaluation's attempts, in %, with the count in brackets.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(*named: str) -> None:
    runs = {}
    for item in named:
        name, _, path = item.partition("=")
        runs[name] = json.loads(Path(path, "metrics.json").read_text())
    missing = [n for n, m in runs.items() if "verdicts_by_class" not in m]
    if missing:
        sys.exit(f"no verdicts_by_class in {missing}: evaluate them again with this version")
    rows = sorted({(c, v) for m in runs.values() for c, by in m["verdicts_by_class"].items() for v in by})
    print("| class | verdict | " + " | ".join(runs) + " |\n| --- | --- |" + " --- |" * len(runs))
    for c, v in rows:
        cells = []
        for m in runs.values():
            n = m["verdicts_by_class"].get(c, {}).get(v, 0)
            cells.append(f"{100 * n / m['attempts']:.1f} ({n})" if n else "-")
        print(f"| {c} | {v} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(*sys.argv[1:])
