"""The same checkpoints evaluated with and without the policy's pick centring, scene by scene: a Markdown table (one
row per checkpoint, then one per group of checkpoints pooled over runs x scenes) and a PNG of the paired gains.

    .venv/bin/python docs/results/pick_centring/compare.py OUT.png GROUP:LABEL=CENTRED,PLAIN ...

CENTRED and PLAIN are evaluation folders of run_scenes.py (episodes/*.pkl or a metrics.json with per-episode rows)
on the same scenes; rows with the same GROUP also pool into one row for the group, and every row into "all".
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lerobot_uncgrasp.eval.metrics import ci95, saved_episodes  # noqa: E402

METRICS = ("grasp_success_rate", "clearing_rate")
BLOCKS = "irregular"  # the twin's irregular class: the blocks, whose picks miss the seal (docs/results/block_geometry)


def paired(pairs: list[tuple[str, str]]) -> dict[str, list[float]]:
    """Per metric, the differences centred − plain over every pair's shared scenes."""
    out = {m: [] for m in METRICS}
    for centred, plain in pairs:
        a, b = saved_episodes(centred), saved_episodes(plain)
        if not a or not b:
            sys.exit(f"no evaluation in {centred if not a else plain!r}")
        for m in METRICS:
            out[m] += [getattr(a[s], m) - getattr(b[s], m) for s in sorted(set(a) & set(b))]
    return out


def pooled(folders: list[str], metric: str) -> float:
    episodes = [e for f in folders for e in saved_episodes(f).values()]
    return sum(getattr(e, metric) for e in episodes) / len(episodes)


def blocks_held(folders: list[str]) -> str:
    held = tried = 0
    for f in folders:
        row = json.loads(Path(f, "metrics.json").read_text()).get("per_class", {}).get(BLOCKS, {})
        held, tried = held + row.get("successes", 0), tried + row.get("attempts", 0)
    return f"{100 * held / tried:.1f} % of {tried}" if tried else "n/a"


def row(label: str, pairs: list[tuple[str, str]]) -> tuple[str, dict[str, list[float]]]:
    d = paired(pairs)
    centred, plain = [c for c, _ in pairs], [p for _, p in pairs]
    cells = [label, str(len(pairs))]
    for m in METRICS:
        cells += [f"{100 * pooled(plain, m):.1f} → {100 * pooled(centred, m):.1f}",
                  f"{100 * sum(d[m]) / len(d[m]):+.1f} ± {100 * ci95(d[m]):.1f}"]
    cells.append(f"{blocks_held(plain)} → {blocks_held(centred)}")
    return "| " + " | ".join(cells) + " |", d


def main(out: Path, specs: list[str]) -> None:
    groups: dict[str, list[tuple[str, tuple[str, str]]]] = {}
    for spec in specs:
        group, _, rest = spec.partition(":")
        label, _, folders = rest.partition("=")
        centred, plain = folders.split(",")
        groups.setdefault(group, []).append((label, (centred, plain)))
    print("| checkpoint | runs | success [%] plain → centred | paired [points] | clearing [%] plain → centred "
          "| paired [points] | irregular (blocks) held plain → centred |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    plotted = []
    for group, members in groups.items():
        for label, pair in members:
            line, d = row(f"{group} {label}", [pair])
            print(line)
            plotted.append((f"{group} {label}", d))
    everything = [pair for members in groups.values() for _, pair in members]
    for group, members in groups.items():
        if len(members) > 1:
            line, d = row(f"**{group}, pooled**", [pair for _, pair in members])
            print(line)
            plotted.append((f"{group} (pooled)", d))
    line, d = row("**all checkpoints, pooled**", everything)
    print(line)
    plotted.append(("all (pooled)", d))

    fig, axes = plt.subplots(1, 2, figsize=(10, 0.35 * len(plotted) + 1.5), sharey=True)
    y = list(range(len(plotted)))[::-1]
    for ax, m, title in zip(axes, METRICS, ("grasp success", "clearing"), strict=True):
        means = [100 * sum(d[m]) / len(d[m]) for _, d in plotted]
        cis = [100 * ci95(d[m]) for _, d in plotted]
        ax.errorbar(means, y, xerr=cis, fmt="o", color="tab:blue", capsize=3)
        ax.axvline(0, color="grey", lw=1)
        ax.set_title(f"{title}: centred − plain [points]")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [label for label, _ in plotted])
    fig.suptitle("pick centring on the 60 held-out hard scenes (paired, mean ± 95 % CI)")
    fig.tight_layout()
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), sys.argv[2:])
