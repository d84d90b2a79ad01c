"""Pool the evaluations of several run seeds of one method: mean and 95 % CI over run seeds x scenes.

    .venv/bin/python docs/results/online96/pool.py OUT EVAL_DIR [EVAL_DIR ...]

Each EVAL_DIR is a `docs/results/twin/run_scenes.py` output (episodes/*.pkl); OUT gets metrics.json from
`eval.metrics.aggregate` over all their episodes together, as if one evaluation had run them. When an EVAL_DIR
holds only its metrics.json (as the reports keep them under docs/results/*/metrics/), the pool is made of the
scenes' rows: success and clearing over runs x scenes and the counts, and per class the summed counts with their
pooled rates (no per-class interval: the rows do not say which class each attempt was aimed at). `per_run` gives each
run's own success and clearing and a 95 % CI over runs (the seed-to-seed spread).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from lerobot_uncgrasp.eval.metrics import EpisodeResult, aggregate, ci95, saved_episodes


def episode_of_row(row) -> EpisodeResult:
    """A scene's row of a metrics.json (`EpisodeResult.row()`) back as an episode, without its attempts' classes."""
    fields = {k: getattr(row, k) for k in EpisodeResult.__dataclass_fields__ if hasattr(row, k)}
    return EpisodeResult(**{**fields, "objects_picked": row.objects_removed})


def pooled_per_class(folders: tuple[str, ...]) -> dict[str, dict]:
    """Per class, the folders' metrics.json counts summed, with their pooled rates (no interval: a scene's row does
    not say which class each attempt was aimed at)."""
    per_class: dict[str, dict] = {}
    for folder in folders:
        for cls, m in json.loads((Path(folder) / "metrics.json").read_text()).get("per_class", {}).items():
            pooled = per_class.setdefault(cls, dict.fromkeys(("attempts", "successes", "objects_total", "objects_removed"), 0))
            for k in pooled:
                pooled[k] += m[k]
    for m in per_class.values():
        m["pooled_grasp_success_rate"] = m["successes"] / m["attempts"] if m["attempts"] else float("nan")
        m["pooled_clearing_rate"] = m["objects_removed"] / m["objects_total"] if m["objects_total"] else float("nan")
        m.update(grasp_success_rate=m["pooled_grasp_success_rate"], clearing_rate=m["pooled_clearing_rate"],
                 grasp_success_rate_ci95=float("nan"), clearing_rate_ci95=float("nan"))
    return per_class


def per_run(runs: list[list]) -> dict:
    """Each run's own success and clearing (its mean over its scenes' episodes), and their mean with a 95 % CI over runs:
    the seed-to-seed spread, which the interval over runs x scenes counts only as scene noise."""
    out = {}
    for name in ("grasp_success_rate", "clearing_rate"):
        means = [sum(getattr(e, name) for e in run) / len(run) for run in runs]
        out[name], out[f"{name}_mean"], out[f"{name}_ci95"] = means, sum(means) / len(means), ci95(means)
    return out


def main(out: str, *folders: str) -> None:
    runs = [[e for _, e in sorted(saved_episodes(f).items())] for f in folders]
    episodes = [e for run in runs for e in run]
    if any(not hasattr(e, "attempt_classes") for e in episodes):  # some folders keep only their metrics.json
        metrics = {**aggregate([episode_of_row(e) for e in episodes]), "per_class": pooled_per_class(folders)}
    else:
        metrics = aggregate(episodes)
    metrics = {"sources": list(folders), **metrics, "per_run": per_run(runs)}
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "metrics.json").write_text(json.dumps(metrics, indent=1))
    print(f"{len(episodes)} episodes: success {100 * metrics['grasp_success_rate']:.1f} ± "
          f"{100 * metrics['grasp_success_rate_ci95']:.1f} %, clearing {100 * metrics['clearing_rate']:.1f} ± "
          f"{100 * metrics['clearing_rate_ci95']:.1f} %")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
