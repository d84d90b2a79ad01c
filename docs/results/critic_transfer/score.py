"""What critics predict for recorded grasps they never trained on (`record.py`): how well their Q ranks the grasps
that held above those that failed (AUC), how far it lies from the outcomes (Brier, mean Q − held share), per class.

    .venv/bin/python docs/results/critic_transfer/score.py OUT.md GRASPS.npz [GRASPS.npz ...] \
        --critic NAME=CHECKPOINT [--critic NAME=CHECKPOINT ...]

Q is each critic's ensemble mean at the executed pixel and tilt, on the maps the grasp was decided on (the
critic's per-pixel path, `critic_q_at`). Intervals: 95 %, by resampling the scenes (2000 draws). Writes OUT.md,
OUT's .png (AUC per class, the critics grouped by the part of their name before the last "_"), and OUT's .q.npz
(every agent's Q at every grasp; a second run with the same critics reads it instead of recomputing).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from lerobot_uncgrasp.online.policies import make_processors
from lerobot_uncgrasp.perception.topdown import TopDownMaps
from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

DRAWS = 2000


def load_grasps(paths: list[Path]) -> dict[str, np.ndarray]:
    parts = [dict(np.load(p)) for p in paths]
    keys = [k for k in parts[0] if k != "checkpoint"]
    grasps = {k: np.concatenate([p[k] for p in parts]) for k in keys}
    grasps["source"] = np.concatenate([np.full(len(p["success"]), n) for n, p in enumerate(parts)])
    return grasps


@torch.no_grad()
def critic_q(checkpoint: str, grasps: dict[str, np.ndarray], batch_size: int = 16) -> np.ndarray:
    """(G, N): every agent's Q at each grasp's executed pixel and tilt."""
    policy = UncGraspPolicy.from_pretrained(checkpoint).eval()
    preprocessor, _ = make_processors(policy.config, Path(checkpoint))
    out = []
    for start in range(0, len(grasps["success"]), batch_size):
        sl = slice(start, start + batch_size)
        batches = [preprocessor(TopDownMaps(color=c, height=h, mask=m).to_policy_batch())
                   for c, h, m in zip(grasps["color"][sl], grasps["height"][sl], grasps["mask"][sl], strict=True)]
        batch = {k: torch.cat([b[k] for b in batches]) for k in batches[0] if isinstance(batches[0][k], torch.Tensor)}
        _, x = policy._inputs(batch)  # a docs probe: the policy's own network input
        _, critic_emb = policy.model.encode(x)
        pixels = torch.as_tensor(grasps["pixel"][sl], dtype=torch.long)
        tilt = torch.as_tensor(grasps["tilt"][sl], dtype=torch.float32)
        out.append(policy.model.critic_q_at(critic_emb, pixels, tilt).numpy())
    return np.concatenate(out)


def auc(score: np.ndarray, held: np.ndarray) -> float:
    pos, neg = score[held], score[~held]
    if not len(pos) or not len(neg):
        return float("nan")
    ranks = np.argsort(np.argsort(np.concatenate([pos, neg]))) + 1.0
    return float((ranks[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))


def stats(q: np.ndarray, held: np.ndarray) -> dict[str, float]:
    return {"auc": auc(q, held), "brier": float(np.mean((np.clip(q, 0, 1) - held) ** 2)),
            "bias": float(q.mean() - held.mean())}


def with_interval(q: np.ndarray, held: np.ndarray, scenes: np.ndarray, rng) -> dict[str, tuple[float, float]]:
    """Each statistic with its 95 % half-width, resampling whole scenes."""
    point = stats(q, held)
    ids = np.unique(scenes)
    members = {s: np.flatnonzero(scenes == s) for s in ids}
    draws = []
    for _ in range(DRAWS):
        pick = np.concatenate([members[s] for s in rng.choice(ids, len(ids))])
        draws.append(stats(q[pick], held[pick]))
    return {k: (v, float(np.nanpercentile([d[k] for d in draws], 97.5) - np.nanpercentile([d[k] for d in draws], 2.5)) / 2)
            for k, v in point.items()}


def breakdown(title: str, q: dict[str, np.ndarray], held: np.ndarray, parts: dict[str, np.ndarray]) -> list[str]:
    """A table of each critic's AUC / mean Q − held share on each part of the grasps (boolean selections)."""
    lines = ["", f"{title} (AUC / mean Q − held share; grasps, held):", "",
             "| critic | " + " | ".join(f"{name} ({sel.sum()}, {100 * held[sel].mean():.0f} %)" for name, sel in parts.items()) + " |",
             "| --- |" + " --- |" * len(parts)]
    for name, member_q in q.items():
        cells = [stats(member_q.mean(axis=1)[sel], held[sel]) for sel in parts.values()]
        lines.append(f"| {name} | " + " | ".join(f"{c['auc']:.3f} / {c['bias']:+.3f}" for c in cells) + " |")
    return lines


def plot_auc_by_class(path: Path, q: dict[str, np.ndarray], held: np.ndarray, object_class: np.ndarray,
                      classes: list[str]) -> None:
    """Bars: each group of critics' AUC (mean over its members, a dot per member), overall and per class."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list[str]] = {}
    for name in q:
        groups.setdefault(name.rsplit("_", 1)[0] if "_" in name else name, []).append(name)
    parts = ["all"] + [c for c in classes if (object_class == c).sum() >= 20]
    fig, ax = plt.subplots(figsize=(1.6 * len(parts) + 2, 3.6))
    width = 0.8 / len(groups)
    for g, (group, names) in enumerate(groups.items()):
        for k, part in enumerate(parts):
            sel = np.ones_like(held) if part == "all" else object_class == part
            values = [auc(q[n].mean(axis=1)[sel], held[sel]) for n in names]
            x = k + (g - (len(groups) - 1) / 2) * width
            ax.bar(x, np.mean(values), width, color=f"C{g}", label=group if k == 0 else None)
            ax.plot([x] * len(values), values, "k.", ms=3)
    ax.axhline(0.5, color="gray", lw=0.8, ls="--")
    ax.set_xticks(range(len(parts)), parts)
    ax.set_ylim(0.4, 0.9)
    ax.set_ylabel("AUC of Q: held vs failed grasps")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def parse_args(doc: str) -> argparse.Namespace:
    """The probes' command line: OUT.md GRASPS.npz [...] --critic NAME=CHECKPOINT [...]."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out", type=Path)
    p.add_argument("grasps", nargs="+", type=Path)
    p.add_argument("--critic", action="append", required=True, metavar="NAME=CHECKPOINT")
    return p.parse_args()


def main() -> None:
    args = parse_args(__doc__)
    grasps = load_grasps(args.grasps)
    held, scenes = grasps["success"].astype(bool), grasps["scene"] * 10 + grasps["source"]
    classes = sorted(set(grasps["object_class"]))
    critics = dict(c.split("=", 1) for c in args.critic)
    cache = args.out.with_suffix(".q.npz")
    q = dict(np.load(cache)) if cache.exists() else {}
    q = {name: q[name] if name in q else critic_q(path, grasps) for name, path in critics.items()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(cache, **q)
    lines = [f"{len(held)} grasps ({100 * held.mean():.1f} % held) from {', '.join(str(g) for g in args.grasps)}; "
             f"{len(np.unique(grasps['scene']))} scenes", "",
             "| critic | AUC | Brier | mean Q − held share | agents' AUC |", "| --- | --- | --- | --- | --- |"]
    rng = np.random.default_rng(0)
    for name, member_q in q.items():
        s = with_interval(member_q.mean(axis=1), held, scenes, rng)
        agents = " / ".join(f"{auc(member_q[:, j], held):.3f}" for j in range(member_q.shape[1]))
        lines.append(f"| {name} | {s['auc'][0]:.3f} ± {s['auc'][1]:.3f} | {s['brier'][0]:.3f} ± {s['brier'][1]:.3f} "
                     f"| {s['bias'][0]:+.3f} ± {s['bias'][1]:.3f} | {agents} |")
    lines += breakdown("Per class", q, held, {str(c): grasps["object_class"] == c for c in classes})
    if len(args.grasps) > 1:
        lines += breakdown("Per recorded grasper", q, held, {g.stem: grasps["source"] == n for n, g in enumerate(args.grasps)})
    args.out.write_text("\n".join(lines) + "\n")
    plot_auc_by_class(args.out.with_suffix(".png"), q, held, grasps["object_class"], classes)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
