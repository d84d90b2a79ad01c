"""Do the heuristic labels and the critic tell a block grasp that holds from one that fails? (docs/results/irregular)

    MUJOCO_GL=egl python docs/results/irregular/probe.py CHECKPOINT OUT.jsonl 920001,920002,... [--policy_overrides JSON]
    python docs/results/irregular/probe.py --table OUT.jsonl [OUT2.jsonl ...]

One JSON line per greedy attempt: scene_seed, pixel, the policy's Q and member std there, the label Q there and the
labels' best on the map, the grasped object's class, success and the twin's verdict. `--table` gives, per class,
the mean label Q and Q of held and failed attempts and how well each ranks them (AUC: 0.5 is no better than chance).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lerobot_uncgrasp.eval.metrics import failure_verdict
from lerobot_uncgrasp.eval.run import LabelsGrasper, PolicyGrasper, default_eval_env, run_episodes


class LabelProbingGrasper(PolicyGrasper):
    def __init__(self, path: str, out: Path, overrides: dict):
        super().__init__(path)
        for k, v in overrides.items():
            setattr(self.policy.config, k, v)
        self.out, self.pending = out, None

    def act(self, env):
        labels = LabelsGrasper().labels(env)
        batch = self.observation(env)
        with torch.no_grad():
            maps = self.policy.predict_maps(batch)
        action = super().act(env)
        if action is None:
            return None
        r, c = (int(x) for x in self.policy.last_selection["pixel"][0].tolist())
        members = maps.get("member_q")
        self.pending = {"pixel": [r, c], "q": float(maps["q"][0, r, c]), "label_q": float(labels.q[r, c]),
                        "label_best": float(labels.q.max()),
                        "member_std": float(members[0, :, r, c].std(unbiased=False)) if members is not None else None}
        return action

    def outcome(self, scene_seed: int, info: dict) -> None:
        super().outcome(scene_seed, info)
        if self.pending is None:
            return
        success = bool(info.get("grasp_success", False))
        row = dict(self.pending, scene_seed=int(scene_seed), success=success, object_class=str(info.get("object_class", "")),
                   verdict=failure_verdict(success, info.get("failure_reason")), refused=bool(info.get("refused", False)))
        with self.out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        self.pending = None


def auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """P(a held attempt's score > a failed one's), ties half."""
    pos, neg = scores[positive], scores[~positive]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    greater = (pos[:, None] > neg[None, :]).mean() + 0.5 * (pos[:, None] == neg[None, :]).mean()
    return float(greater)


def table(paths: list[str]) -> str:
    lines = ["| probe | class | attempts | held [%] | label Q held / failed | label AUC | Q held / failed | Q AUC |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for path in paths:
        rows = [json.loads(s) for s in Path(path).read_text().splitlines() if s.strip()]
        for cls in sorted({r["object_class"] for r in rows}):
            sel = [r for r in rows if r["object_class"] == cls and not r["refused"]]
            ok = np.array([r["success"] for r in sel], dtype=bool)
            lq, q = (np.array([r[k] for r in sel]) for k in ("label_q", "q"))
            lines.append(f"| {Path(path).stem} | {cls or 'none'} | {len(sel)} | {100 * ok.mean():.1f} "
                         f"| {lq[ok].mean():.2f} / {lq[~ok].mean():.2f} | {auc(lq, ok):.2f} "
                         f"| {q[ok].mean():.2f} / {q[~ok].mean():.2f} | {auc(q, ok):.2f} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoint", nargs="?")
    p.add_argument("out", nargs="?")
    p.add_argument("seeds", nargs="?")
    p.add_argument("--policy_overrides", default='{"min_grasp_q": 0.1, "retry_area_radius": 0.045}')
    p.add_argument("--table", nargs="+")
    a = p.parse_args()
    if a.table:
        print(table(a.table))
        return
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    grasper = LabelProbingGrasper(a.checkpoint, out, json.loads(a.policy_overrides))
    run_episodes(grasper, default_eval_env(), [int(s) for s in a.seeds.split(",")], label=Path(a.checkpoint).name)


if __name__ == "__main__":
    main()
