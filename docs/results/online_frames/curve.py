"""The learning curve of online runs, greedy on the held-out scenes: step 0 is the offline checkpoint's
evaluation, 3000 the run's final one, the steps between from EVAL/curve/<run>_<step>/ (run_scenes.py outputs).

    .venv/bin/python docs/results/online_frames/curve.py EVAL LABELS RUN [RUN ...] [--out DIR]
LABELS is the labels' evaluation; RUN e.g. epi_adaptive_s1. Writes curve.png into DIR (default: beside this
script) and prints a Markdown table (success ± 95 % CI over scenes, in %).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lerobot_uncgrasp.eval.plots import plot_curves


def curve(eval_dir: Path, run: str) -> list[dict]:
    rows = [{"step": 0, **json.loads((eval_dir / "offline" / "metrics.json").read_text())}]
    for m in sorted((eval_dir / "curve").glob(f"{run}_*/metrics.json")):
        rows.append({"step": int(m.parent.name.rsplit("_", 1)[1]), **json.loads(m.read_text())})
    rows.append({"step": 3000, **json.loads((eval_dir / run / "metrics.json").read_text())})
    return rows


def main(eval_dir: str, labels_dir: str, *runs: str, out: Path = Path(__file__).parent) -> None:
    curves = {run: curve(Path(eval_dir), run) for run in runs}
    labels = {"labels": json.loads((Path(labels_dir) / "metrics.json").read_text())}
    plot_curves(Path(out) / "curve.png", curves, title="online learning, greedy, 20 held-out hard scenes",
                references=labels, band="ci95")
    steps = sorted({r["step"] for rows in curves.values() for r in rows})
    print("| run | " + " | ".join(str(s) for s in steps) + " |\n| --- |" + " --- |" * len(steps))
    for run, rows in curves.items():
        by_step = {r["step"]: r for r in rows}
        print(f"| {run} | " + " | ".join(
            f"{100 * by_step[s]['grasp_success_rate']:.1f} ± {100 * by_step[s]['grasp_success_rate_ci95']:.1f}" if s in by_step else "-"
            for s in steps) + " |")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("eval_dir")
    p.add_argument("labels_dir")
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", type=Path, default=Path(__file__).parent)
    args = p.parse_args()
    main(args.eval_dir, args.labels_dir, *args.runs, out=args.out)
