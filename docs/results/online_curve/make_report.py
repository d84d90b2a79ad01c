"""Learning curves and tables of docs/results/online_curve/report.md from per-checkpoint evaluations.

    .venv/bin/python docs/results/online_curve/make_report.py --offline EVAL_DIR \
        --curve "epistemic adaptive=EVAL_PREFIX" --curve "sac=EVAL_PREFIX" \
        --refs labels=DIR oracle=DIR random=DIR --out docs/results/online_curve

EVAL_PREFIX: a checkpoint's evaluation lives in EVAL_PREFIX_<step, 6 digits> (a `run_scenes.py` or
`uncgrasp-eval` output with metrics.json); the offline evaluation is every curve's step 0. Writes
curve.png (success and clearing, shaded: 95 % CI over scenes), curve.md (every point) and, through
docs/results/twin/make_report.py, the per-class tables and plot of each curve's last checkpoint beside
the offline policy and the references.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "twin"))
from make_report import pct, tables  # noqa: E402

from lerobot_uncgrasp.eval.plots import plot_curves, plot_per_class  # noqa: E402


def load(folder: str | Path) -> dict:
    return json.loads((Path(folder) / "metrics.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--offline", required=True)
    ap.add_argument("--curve", action="append", default=[], help="NAME=EVAL_PREFIX")
    ap.add_argument("--refs", nargs="*", default=[], help="NAME=DIR")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    offline = load(args.offline)
    refs = {n: load(d) for n, d in (s.split("=", 1) for s in args.refs)}
    curves, last = {}, {}
    for spec in args.curve:
        name, prefix = spec.split("=", 1)
        prefix = Path(prefix)
        points = [{"step": 0, **offline}]
        for folder in sorted(prefix.parent.glob(prefix.name + "_*")):
            if (folder / "metrics.json").exists() and folder.name.rsplit("_", 1)[-1].isdigit():
                points.append({"step": int(folder.name.rsplit("_", 1)[-1]), **load(folder)})
        curves[name] = sorted(points, key=lambda p: p["step"])
        last[f"{name} ({curves[name][-1]['step']} steps)"] = curves[name][-1]
    args.out.mkdir(parents=True, exist_ok=True)
    plot_curves(args.out / "curve.png", curves, title="held-out hard bins, 95 % CI over scenes", references=refs, band="ci95")
    lines = ["| method | online steps | grasp success [%] | clearing [%] | attempts | successes | scenes |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, points in curves.items():
        for p in points:
            lines.append(f"| {name} | {p['step']} | {pct(p['grasp_success_rate'], p.get('grasp_success_rate_ci95'))} | "
                         f"{pct(p['clearing_rate'], p.get('clearing_rate_ci95'))} | {p['attempts']} | {p['successes']} | {p['episodes']} |")
    (args.out / "curve.md").write_text("Mean ± 95 % CI half-width (Student t) over scenes.\n\n" + "\n".join(lines) + "\n")
    final = {"offline": offline, **last, **refs}
    (args.out / "tables.md").write_text(tables(final))
    plot_per_class(args.out / "per_class.png", {n: m["per_class"] for n, m in final.items() if m.get("per_class")})
    print("\n".join(lines))


if __name__ == "__main__":
    main()
