"""PNG figures: learning curves, method comparisons, and the paper's map figure (reward map and
normalised uncertainty maps of one scene)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def normalise(m: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Scale a map to [0, 1] over its valid pixels (min-max); invalid pixels become 0."""
    m = np.asarray(m, dtype=float)
    valid = np.isfinite(m) if mask is None else (np.asarray(mask, bool) & np.isfinite(m))
    if not valid.any():
        return np.zeros_like(m)
    lo, hi = m[valid].min(), m[valid].max()
    out = (m - lo) / (hi - lo) if hi > lo else np.zeros_like(m)
    return np.where(valid, out, 0.0)


def plot_map_figure(path: Path, color: np.ndarray, maps: dict[str, np.ndarray], mask: np.ndarray,
                    pixel: tuple[int, int] | None = None, title: str = "") -> None:
    """color (H, W, 3) uint8; maps: q and v_epistemic / v_aleatoric / v_total (H, W) -> one PNG row."""
    panels = [("color", color, None)]
    panels.append(("reward map Q", np.where(mask, maps["q"], np.nan), "viridis"))
    for key, name in (("v_epistemic", "epistemic"), ("v_aleatoric", "aleatoric"), ("v_total", "total")):
        if key in maps:
            panels.append((f"{name} (normalised)", np.where(mask, normalise(maps[key], mask), np.nan), "magma"))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 2.8))
    for ax, (name, img, cmap) in zip(np.atleast_1d(axes), panels, strict=True):
        if cmap is None:
            ax.imshow(img)
        else:
            im = ax.imshow(img, cmap=cmap, vmin=0.0, vmax=1.0 if "normalised" in name else None)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        if pixel is not None:
            ax.plot(pixel[1], pixel[0], "c+", markersize=10, mew=2)
        ax.set_title(name, fontsize=9)
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_curves(path: Path, curves: dict[str, list[dict]], title: str = "", references: dict[str, dict] | None = None,
                band: str = "std") -> None:
    """curves: {method: [{step, grasp_success_rate, grasp_success_rate_std, clearing_rate, ...}]};
    references: {name: metrics} drawn as horizontal lines (e.g. the oracle); the shaded band is
    each point's `{metric}_{band}` (band "std" or "ci95")."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in ((axes[0], "grasp_success_rate", "grasp success rate"), (axes[1], "clearing_rate", "clearing rate")):
        for method, rows in curves.items():
            rows = sorted(rows, key=lambda r: r["step"])
            x = np.array([r["step"] for r in rows])
            y = np.array([r[key] for r in rows])
            s = np.array([r.get(f"{key}_{band}", 0.0) for r in rows])
            ax.plot(x, y, marker="o", label=method)
            ax.fill_between(x, y - s, y + s, alpha=0.15)
        for (name, m), style in zip((references or {}).items(), ("--", ":", "-."), strict=False):
            ax.axhline(m[key], color="gray", linestyle=style, label=name)
        ax.set_xlabel("online learner steps")
        ax.set_ylabel(label)
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8, loc="lower right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bars(path: Path, results: dict[str, dict], title: str = "", error: str = "std") -> None:
    """results: {method: metrics} -> grouped bars of success and clearing rate, with the metrics' `{key}_{error}`
    as error bars ("std", or "ci95" for the 95 % confidence interval's half-width)."""
    methods = list(results)
    x = np.arange(len(methods))
    fig, ax = plt.subplots(figsize=(max(5, 1.3 * len(methods) + 2), 3.8))
    for offset, key, label in ((-0.2, "grasp_success_rate", "grasp success"), (0.2, "clearing_rate", "clearing")):
        y = [results[m][key] for m in methods]
        e = [results[m].get(f"{key}_{error}", 0.0) for m in methods]
        ax.bar(x + offset, y, 0.4, yerr=e, capsize=3, label=label)
    ax.set_xticks(x, methods, rotation=20, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_episode_outcomes(path: Path, outcomes: list[list[int]], title: str = "") -> None:
    """Cumulative successes over attempts, one line per episode."""
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for i, o in enumerate(outcomes):
        ax.step(np.arange(1, len(o) + 1), np.cumsum(o), where="post", label=f"episode {i}")
    ax.set_xlabel("attempt")
    ax.set_ylabel("objects removed")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


CLASS_ORDER = ("regular", "transparent", "curved", "irregular")


def plot_per_class(path: Path, results: dict[str, dict[str, dict]], title: str = "") -> None:
    """Grasp success and clearing per object class, one bar per method with its 95 % CI over scenes.

    results: {method: metrics["per_class"]} ({class: {"grasp_success_rate", "grasp_success_rate_ci95",
    "clearing_rate", "clearing_rate_ci95", ...}})."""
    present = {c for per in results.values() for c in per}
    classes = [c for c in CLASS_ORDER if c in present] + sorted(present - set(CLASS_ORDER))
    methods = list(results)
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(classes))
    fig, axes = plt.subplots(1, 2, figsize=(max(6.0, 1.6 * len(classes) * 2), 3.4), sharey=True)
    for ax, key, name in ((axes[0], "grasp_success_rate", "grasp success"), (axes[1], "clearing_rate", "clearing")):
        for k, method in enumerate(methods):
            per = results[method]
            vals = [100 * per.get(c, {}).get(key, np.nan) for c in classes]
            errs = [100 * np.nan_to_num(per.get(c, {}).get(f"{key}_ci95", np.nan)) for c in classes]
            ax.bar(x + (k - (len(methods) - 1) / 2) * width, vals, width, yerr=errs, capsize=2, label=method)
        ax.set_xticks(x, classes, fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_title(f"{name} per class [%]", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
