"""Do the heuristic labels and the critic tell a block grasp that holds from one that fails? (docs/results/irregular)

    MUJOCO_GL=egl python docs/results/irregular/probe.py CHECKPOINT OUT.jsonl 920001,920002,... [--policy_overrides JSON]
    python docs/results/irregular/probe.py --table OUT.jsonl [OUT2.jsonl ...] [--blocks OUT.jsonl]

One JSON line per greedy attempt: scene_seed, pixel, the policy's Q and member std there, the label Q there and the
labels' best on the map, the grasped object's class, success and the twin's verdict; from the twin's ground truth, the
aimed-at object's kind and mass and the horizontal distance [m] from the pick to its centre of mass (com_distance) and
to its body's centre (centre_distance). `--table` gives, per class,
the mean label Q and Q of held and failed attempts and how well each ranks them (AUC: 0.5 is no better than chance).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lerobot_uncgrasp.constants import OBS_MASK
from lerobot_uncgrasp.eval.metrics import failure_verdict
from lerobot_uncgrasp.eval.run import LabelsGrasper, PolicyGrasper, default_eval_env, run_episodes


class LabelProbingGrasper(PolicyGrasper):
    def __init__(self, path: str, out: Path, overrides: dict, compare: str | None = None):
        super().__init__(path)
        self.compare = PolicyGrasper(compare) if compare else None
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
        scene = env.unwrapped.scene
        target = scene.target_object(action)
        state = next((o for o in scene.object_states() if o.name == target), None)
        if state is not None:  # ground truth, for the analysis only: how far the pick is from what the lift must carry
            self.pending["com_distance"] = float(np.hypot(*(np.asarray(action[:2]) - state.com[:2])))
            self.pending["centre_distance"] = float(np.hypot(*(np.asarray(action[:2]) - state.position[:2])))
            self.pending["kind"] = state.spec.kind
            self.pending["mass"] = state.mass
        if self.compare is not None:
            seen = self.compare.observation(env)
            with torch.no_grad():
                other = self.compare.policy.predict_maps(seen)["q"][0]
            self.pending["q_compare"] = float(other[r, c])
            self.pending["q_compare_best"] = float(other[seen[OBS_MASK][0, 0] > 0.5].max())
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


def auc_interval(scores: np.ndarray, positive: np.ndarray, resamples: int = 1000) -> str:
    """The AUC with a 95 % bootstrap interval over the attempts (half its width)."""
    rng = np.random.default_rng(0)
    idx = rng.integers(len(scores), size=(resamples, len(scores)))
    boot = np.array([auc(scores[i], positive[i]) for i in idx])
    lo, hi = np.nanpercentile(boot, [2.5, 97.5])
    return f"{auc(scores, positive):.2f} ± {(hi - lo) / 2:.2f}"


def mean(x: np.ndarray) -> str:
    return f"{x.mean():.2f}" if len(x) else "-"


def table(paths: list[str]) -> str:
    """Per probe and class: what held, and how the label Q, the policy's Q and (with `--compare`) the other
    checkpoint's Q at the same picks rank held against failed."""
    lines = ["| probe | class | attempts | held [%] | label Q held / failed | label AUC | Q held / failed | Q AUC "
             "| the other checkpoint's Q there, held / failed | its AUC |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for path in paths:
        rows = [json.loads(s) for s in Path(path).read_text().splitlines() if s.strip()]
        for cls in sorted({r["object_class"] for r in rows} - {""}):
            sel = [r for r in rows if r["object_class"] == cls and not r["refused"]]
            ok = np.array([r["success"] for r in sel], dtype=bool)
            cells = []
            for key in ("label_q", "q", "q_compare"):
                if all(key in r for r in sel):
                    x = np.array([r[key] for r in sel])
                    cells += [f"{mean(x[ok])} / {mean(x[~ok])}", auc_interval(x, ok)]
                else:
                    cells += ["-", "-"]
            lines.append(f"| {Path(path).stem} | {cls} | {len(sel)} | {100 * ok.mean():.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def block_table(path: str) -> str:
    """The irregular blocks' attempts by the pick's distance to the block's centre of mass and by the block's mass."""
    rows = [json.loads(s) for s in Path(path).read_text().splitlines() if s.strip()]
    rows = [r for r in rows if r["object_class"] == "irregular" and "com_distance" in r and not r["refused"]]
    lines = ["| block attempts | attempts | held [%] | tore off [%] | rim over an edge or a second surface [%] |",
             "| --- | --- | --- | --- | --- |"]

    def row(name: str, sel: list[dict]) -> str:
        n = max(len(sel), 1)
        tore = sum(r["verdict"].startswith("tore off") for r in sel)
        rim = sum(r["verdict"].startswith("rim overhangs") for r in sel)
        return f"| {name} | {len(sel)} | {100 * sum(r['success'] for r in sel) / n:.0f} | {100 * tore / n:.0f} | {100 * rim / n:.0f} |"

    for lo, hi in ((0, 15), (15, 30), (30, 45), (45, 60), (60, 1000)):
        lines.append(row(f"pick {lo}-{hi if hi < 1000 else ''} mm from the centre of mass",
                         [r for r in rows if lo <= 1000 * r["com_distance"] < hi]))
    for lo, hi in ((0, 0.3), (0.3, 0.6), (0.6, 10)):
        lines.append(row(f"mass {lo}-{hi if hi < 10 else ''} kg", [r for r in rows if lo <= r["mass"] < hi]))
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoint", nargs="?")
    p.add_argument("out", nargs="?")
    p.add_argument("seeds", nargs="?")
    p.add_argument("--policy_overrides", default='{"min_grasp_q": 0.1, "retry_area_radius": 0.045}')
    p.add_argument("--compare", help="a second checkpoint: its Q at each pick (q_compare) and its best Q (q_compare_best)")
    p.add_argument("--table", nargs="+")
    p.add_argument("--blocks", help="a probe's rows: its block attempts by distance to the centre of mass and by mass")
    a = p.parse_args()
    if a.table or a.blocks:
        print("\n\n".join(([table(a.table)] if a.table else []) + ([block_table(a.blocks)] if a.blocks else [])))
        return
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    grasper = LabelProbingGrasper(a.checkpoint, out, json.loads(a.policy_overrides), a.compare)
    run_episodes(grasper, default_eval_env(), [int(s) for s in a.seeds.split(",")], label=Path(a.checkpoint).name)


if __name__ == "__main__":
    main()
