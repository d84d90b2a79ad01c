"""Which of a checkpoint's greedy picks fail: every attempt's label Q at the pick against the labels' best, the
angle between the policy's and the labels' approach there, whether it retries a failed spot, and the outcome.

    MUJOCO_GL=egl .venv/bin/python docs/results/offline_labels/pick_outcomes.py CHECKPOINT OUT.jsonl [SEEDS] \
        [--policy_overrides '{"retry_exclusion_radius": 0.015}']

Runs `uncgrasp-eval`'s protocol (`default_eval_env`, greedy, default the 20 held-out hard scenes 910001-910020)
and writes one JSON line per attempt; `--summary OUT.jsonl` prints success by label ratio and by tilt gap.
If the policy's failures sit where the labels rate its pick far below their best, the critic's ranking is what
costs; if they sit at near-best picks, the pixel is as good as the labels' and the cost is elsewhere.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from lerobot_uncgrasp.cell.workspace import approach_from_angles
from lerobot_uncgrasp.eval.run import LabelsGrasper, PolicyGrasper, default_eval_env, run_episodes

CUP_RADIUS_CELLS = 4.8  # 15 mm at 96x128


class RecordingGrasper(PolicyGrasper):
    def __init__(self, path: str, out: Path):
        super().__init__(path)
        self.out, self.rows, self.failed = out, [], []

    def new_episode(self) -> None:
        super().new_episode()
        self.failed = []

    def act(self, env):
        labels = LabelsGrasper().labels(env)
        action = super().act(env)
        if action is None:
            return None
        r, c = (int(v) for v in self.policy.last_selection["pixel"][0].tolist())
        axis_policy, axis_labels = approach_from_angles(*action[3:5]), approach_from_angles(*labels.action[:, r, c])
        best = float(labels.q.max())
        self.rows.append({
            "q": float(self.policy.last_selection["q"][0]), "label_q": float(labels.q[r, c]), "label_best": best, "ratio": float(labels.q[r, c]) / max(best, 1e-6),
            "tilt_gap_deg": float(np.degrees(np.arccos(np.clip(axis_policy @ axis_labels, -1.0, 1.0)))),
            "near_failure": any(np.hypot(r - fr, c - fc) <= CUP_RADIUS_CELLS for fr, fc in self.failed),
            "near_failure_3": any(np.hypot(r - fr, c - fc) <= 3 * CUP_RADIUS_CELLS for fr, fc in self.failed),
            "pixel": [r, c],
        })
        return action

    def outcome(self, scene_seed: int, info: dict) -> None:
        super().outcome(scene_seed, info)
        row = self.rows[-1]
        row.update(scene_seed=int(scene_seed), success=bool(info.get("grasp_success", False)))
        if not row["success"]:
            self.failed.append(tuple(row["pixel"]))
        with self.out.open("a") as f:
            f.write(json.dumps(row) + "\n")


def summary(path: Path) -> None:
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    print(f"{path}: {len(rows)} attempts, success {np.mean([r['success'] for r in rows]):.3f}")
    print("| label Q at the pick / the best | attempts | success |")
    print("| --- | --- | --- |")
    for lo, hi in ((0.95, 9), (0.9, 0.95), (0.8, 0.9), (0.5, 0.8), (-1, 0.5)):
        sel = [r["success"] for r in rows if lo <= r["ratio"] < hi]
        print(f"| [{lo}, {hi}) | {len(sel)} | {np.mean(sel) if sel else float('nan'):.3f} |")
    if "q" in rows[0]:
        print("| the policy's Q at the pick | attempts | success |")
        print("| --- | --- | --- |")
        for lo, hi in ((0.6, 9), (0.4, 0.6), (0.2, 0.4), (-9, 0.2)):
            sel = [r["success"] for r in rows if lo <= r["q"] < hi]
            print(f"| [{lo}, {hi}) | {len(sel)} | {np.mean(sel) if sel else float('nan'):.3f} |")
    print("| tilt gap to the labels' [deg] | attempts | success |")
    print("| --- | --- | --- |")
    for lo, hi in ((0, 5), (5, 10), (10, 20), (20, 90)):
        sel = [r["success"] for r in rows if lo <= r["tilt_gap_deg"] < hi]
        print(f"| [{lo}, {hi}) | {len(sel)} | {np.mean(sel) if sel else float('nan'):.3f} |")
    for name, near in (("within a cup radius of an earlier failure", lambda r: r["near_failure"]),
                       ("within 1-3 cup radii of an earlier failure", lambda r: not r["near_failure"] and r.get("near_failure_3", False)),
                       ("farther from every earlier failure", lambda r: not r.get("near_failure_3", r["near_failure"]))):
        sel = [r["success"] for r in rows if near(r)]
        print(f"| {name} | {len(sel)} | {np.mean(sel) if sel else float('nan'):.3f} |")


def main() -> None:
    if len(sys.argv) >= 3 and sys.argv[1] == "--summary":
        for p in sys.argv[2:]:
            summary(Path(p))
        return
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    args = sys.argv[1:]
    overrides = {}
    if "--policy_overrides" in args:
        i = args.index("--policy_overrides")
        overrides = json.loads(args[i + 1])
        del args[i:i + 2]
    out = Path(args[1])
    out.unlink(missing_ok=True)
    seeds = [int(s) for s in args[2].split(",")] if len(args) > 2 else list(range(910001, 910021))
    grasper = RecordingGrasper(args[0], out)
    for name, value in overrides.items():
        setattr(grasper.policy.config, name, value)
    run_episodes(grasper, default_eval_env(), seeds, 1, None, 0, "recording", progress=False)
    summary(out)


if __name__ == "__main__":
    main()
