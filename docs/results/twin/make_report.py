"""Tables and plots of docs/results/twin/report.md from the metrics.json of `uncgrasp-eval` runs.

    .venv/bin/python docs/results/twin/make_report.py --runs oracle=outputs/twin/oracle labels=outputs/twin/labels \
        random=outputs/twin/random --out docs/results/twin

Writes tables.md (overall, per class, the oracle's calibration) and per_class.png / calibration.png.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from lerobot_uncgrasp.eval.plots import CLASS_ORDER, plot_per_class


def pct(mean: float, ci: float | None = None) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "-"
    if ci is None or math.isnan(ci):
        return f"{100 * mean:.1f}"
    return f"{100 * mean:.1f} ± {100 * ci:.1f}"


def tables(runs: dict[str, dict]) -> str:
    lines = ["| method | grasp success [%] | clearing [%] | attempts | successes | objects | removed | scenes |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, m in runs.items():
        lines.append(f"| {name} | {pct(m['grasp_success_rate'], m.get('grasp_success_rate_ci95'))} | "
                     f"{pct(m['clearing_rate'], m.get('clearing_rate_ci95'))} | {m['attempts']} | {m['successes']} | "
                     f"{m['objects_total']} | {m['objects_removed']} | {m['episodes']} |")
    out = ["Mean ± 95 % CI half-width (Student t) over scenes.", "", *lines, ""]
    if "oracle" in runs and "labels" in runs:
        ratio = runs["labels"]["grasp_success_rate"] / runs["oracle"]["grasp_success_rate"]
        out += [f"Labels' grasp success over the oracle's: {ratio:.2f}.", ""]
    classes = [c for c in (*CLASS_ORDER, "none") if any(c in m.get("per_class", {}) for m in runs.values())]
    out += ["Per object class (success: attempts aimed at the class; clearing: objects of the class in the bin; "
            "\"none\": attempts aimed at no object). Mean ± 95 % CI over the scenes in which the class was "
            "attempted / present; pooled counts in brackets.", ""]
    header = "| class | " + " | ".join(f"{n} success [%] | {n} clearing [%]" for n in runs) + " |"
    out += [header, "| --- |" + " --- | --- |" * len(runs)]
    for c in classes:
        cells = []
        for m in runs.values():
            p = m.get("per_class", {}).get(c)
            if p is None:
                cells += ["-", "-"]
                continue
            cells.append(f"{pct(p['grasp_success_rate'], p['grasp_success_rate_ci95'])} ({p['successes']}/{p['attempts']})")
            cells.append("-" if not p["objects_total"] else
                         f"{pct(p['clearing_rate'], p['clearing_rate_ci95'])} ({p['objects_removed']}/{p['objects_total']})")
        out.append(f"| {c} | " + " | ".join(cells) + " |")
    cal = runs.get("oracle", {}).get("calibration")
    if cal:
        out += ["", "Oracle calibration: its predicted hold (a predicted seal, a predicted lift load under the vacuum's "
                "capacity, nothing resting on the object) against the outcome.", "",
                "| prediction | attempts | held | held [%] |", "| --- | --- | --- | --- |"]
        for key, name in (("predicted_hold", "hold predicted"), ("predicted_no_hold", "no hold predicted"),
                          ("no_seal_predicted", "  of which: no seal predicted")):
            r = cal[key]
            out.append(f"| {name} | {r['attempts']} | {r['successes']} | {pct(r['success_rate'])} |")
        out += ["", "| predicted lift load / capacity | attempts | held | held [%] |", "| --- | --- | --- | --- |"]
        for b in cal["by_predicted_load"]:
            hi = "inf" if b["load_to"] is None else f"{b['load_to']:.2f}"
            out.append(f"| [{b['load_from']:.2f}, {hi}) | {b['attempts']} | {b['successes']} | {pct(b['success_rate'])} |")
    return "\n".join(out) + "\n"


def plot_calibration(path: Path, cal: dict) -> None:
    import matplotlib.pyplot as plt

    bins = [b for b in cal["by_predicted_load"] if b["attempts"]]
    labels = [f"{b['load_from']:.2f}-{'inf' if b['load_to'] is None else f'{b['load_to']:.2f}'}" for b in bins]
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.bar(range(len(bins)), [100 * b["success_rate"] for b in bins])
    for i, b in enumerate(bins):
        ax.text(i, 100 * b["success_rate"] + 1, f"n={b['attempts']}", ha="center", fontsize=7)
    ax.set_xticks(range(len(bins)), labels, fontsize=8)
    ax.set_ylim(0, 110)
    ax.set_xlabel("predicted lift load / vacuum capacity (sealed)")
    ax.set_ylabel("held [%]")
    ax.set_title("oracle calibration", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", nargs="+", required=True, help="name=folder holding metrics.json")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    runs = {}
    for item in args.runs:
        name, folder = item.split("=", 1)
        runs[name] = json.loads((Path(folder) / "metrics.json").read_text())
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tables.md").write_text(tables(runs))
    plot_per_class(args.out / "per_class.png", {n: m["per_class"] for n, m in runs.items() if "per_class" in m},
                   title=f"hard bins, {runs[next(iter(runs))]['episodes']} held-out scenes")
    if runs.get("oracle", {}).get("calibration"):
        plot_calibration(args.out / "calibration.png", runs["oracle"]["calibration"])
    print((args.out / "tables.md").read_text())


if __name__ == "__main__":
    main()
