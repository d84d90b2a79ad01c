"""How uncertain each offline start is about each object class: the ensemble's epistemic and aleatoric standard
deviation (the UCB bonus at δ = 1 under `ucb_scale=std`) at recorded grasps, by the class of the object under them.

    .venv/bin/python docs/results/ood_start/uncertainty_by_class.py OUT.md GRASPS.npz [...] --critic NAME=CHECKPOINT [...]

GRASPS.npz: `docs/results/critic_transfer/record.py`'s rows (the maps each grasp was decided on, its pixel, the class
of the object under it). Per critic and class: the mean epistemic and aleatoric std at the grasp pixels, and the
epistemic std there over its mean on the whole map (valid pixels), the bonus's contrast. Writes OUT.md and OUT's
.png (the epistemic std by class, one bar per critic).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "critic_transfer"))
from score import load_grasps, parse_args  # noqa: E402

from lerobot_uncgrasp.online.policies import make_processors  # noqa: E402
from lerobot_uncgrasp.perception.topdown import TopDownMaps  # noqa: E402
from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy  # noqa: E402


@torch.no_grad()
def stds_at(checkpoint: str, grasps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per grasp: epistemic and aleatoric std at its pixel, and the epistemic std's mean over the valid pixels."""
    policy = UncGraspPolicy.from_pretrained(checkpoint).eval()
    preprocessor, _ = make_processors(policy.config, Path(checkpoint))
    out = {"epi": [], "ale": [], "epi_map": []}
    for c, h, m, (r, col) in zip(grasps["color"], grasps["height"], grasps["mask"], grasps["pixel"], strict=True):
        maps = policy.predict_maps(preprocessor(TopDownMaps(color=c, height=h, mask=m).to_policy_batch()))
        epi = maps["v_epistemic"][0].clamp_min(0).sqrt().numpy()
        ale = maps["v_aleatoric"][0].clamp_min(0).sqrt().numpy()
        out["epi"].append(epi[r, col])
        out["ale"].append(ale[r, col])
        out["epi_map"].append(epi[m].mean())
    return {k: np.asarray(v) for k, v in out.items()}


def main() -> None:
    args = parse_args(__doc__)
    grasps = load_grasps(args.grasps)
    classes = [c for c in ("curved", "irregular", "transparent") if c in set(grasps["object_class"])]
    lines = ["| critic | " + " | ".join(f"{c}: epistemic / aleatoric std (epistemic over its map mean)" for c in classes)
             + " | all grasps: epistemic std | map mean |", "| --- |" + " --- |" * (len(classes) + 2)]
    bars = {}
    for spec in args.critic:
        name, checkpoint = spec.split("=", 1)
        s = stds_at(checkpoint, grasps)
        cells, bars[name] = [], []
        for c in classes:
            k = grasps["object_class"] == c
            bars[name].append(s["epi"][k].mean())
            cells.append(f"{s['epi'][k].mean():.3f} / {s['ale'][k].mean():.3f} ({np.mean(s['epi'][k] / s['epi_map'][k]):.1f}x)")
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {s['epi'].mean():.3f} | {s['epi_map'].mean():.3f} |")
    counts = ", ".join(f"{c} {int((grasps['object_class'] == c).sum())}" for c in classes)
    text = "\n".join([f"Grasps: {len(grasps['success'])} ({counts}) from {', '.join(str(g) for g in args.grasps)}", "", *lines])
    args.out.write_text(text + "\n")
    plot(bars, classes, args.out.with_suffix(".png"))
    print(text)


def plot(bars: dict[str, list[float]], classes: list[str], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / len(bars)
    for k, (name, values) in enumerate(bars.items()):
        ax.bar(np.arange(len(classes)) + k * width, values, width, label=name)
    ax.set_xticks(np.arange(len(classes)) + 0.4 - width / 2, classes)
    ax.set_ylabel("epistemic std at the grasp pixels")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
