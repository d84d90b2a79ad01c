"""Which tilt a centred pick should use, measured counterfactually: at every greedy pick of a centring checkpoint,
the twin's own seal test (`Scene.predict_seal`, nothing moves) for the three grasps the options can send, on the same
scene state:

    plain    the ranked pixel with its own tilt (no centring)
    moved    the moved cell with the actor's tilt there (`pick_centring_radius`, the shipped rule)
    kept     the moved cell with the ranked pixel's tilt (`pick_centring_tilt` "ranked")

beside the cues a tilt rule could read without the twin: the two tilts' difference, the critic's Q of each tilt at
the moved cell, the height roughness around it. The policy executes `moved`; the episode goes on as evaluated.
Writes one JSON row per pick and prints, per class, how often each grasp seals and what each candidate rule would
seal.

    .venv/bin/python docs/results/pick_centring/tilt_probe.py CHECKPOINT SEEDS OUT.jsonl [--radius 0.022]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np
import torch
from probe import CentringProbe

from lerobot_uncgrasp.eval.run import default_eval_env, run_episodes


class TiltProbe(CentringProbe):
    def __init__(self, path: str, radius: float):
        super().__init__(path, radius, pick_centring_tilt="moved")

    def act(self, env):
        batch = self.observation(env)
        action = super().act(env)
        if action is None:
            return None
        scene, maps = env.unwrapped.scene, env.unwrapped.last_maps
        grid, sel, policy = scene.grid, self.policy.last_selection, self.policy
        (r, c), (r0, c0) = sel["pixel"][0].tolist(), sel["ranked_pixel"][0].tolist()
        with torch.no_grad():
            predicted, internals = policy._predict(batch)
            tilt_map = predicted["action_map"][0]
            ranked_tilt = tilt_map[:, r0, c0]
            uniform = ranked_tilt[None, None, :, None, None].expand(1, 1, 2, *tilt_map.shape[1:])
            q_ranked_tilt = policy.model.critic_q(internals["state_features"], uniform).mean(dim=1)[0, r, c]
        x0, y0 = grid.pixel_to_xy(r0, c0)
        plain = np.array([x0, y0, grid.floor_z + maps.height[r0, c0], *ranked_tilt.tolist()], dtype=np.float32)
        kept = np.array([*action[:3], *ranked_tilt.tolist()], dtype=np.float32)
        window = maps.height[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
        seals = {name: scene.predict_seal(a) for name, a in (("plain", plain), ("moved", action), ("kept", kept))}
        self.rows.append({
            "class": scene.object_class_of(scene.target_object(action)),
            "moved_cells": float(np.hypot(r - r0, c - c0)),
            "tilt_moved": [float(v) for v in action[3:5]], "tilt_ranked": ranked_tilt.tolist(),
            "tilt_diff": float(np.hypot(*(action[3:5] - ranked_tilt.numpy()))),
            "q_moved": float(predicted["q"][0, r, c]), "q_kept": float(q_ranked_tilt), "q_ranked": float(predicted["q"][0, r0, c0]),
            "roughness_mm": float(1000 * np.ptp(window)), "missing_share": float(1 - maps.mask[max(r - 2, 0):r + 3, max(c - 2, 0):c + 3].mean()),
            **{f"seal_{k}": bool(s.sealed) for k, s in seals.items()},
            **{f"angle_{k}": float(s.angle) for k, s in seals.items()},
        })
        return action


RULES_TO_TRY = {
    "moved (shipped)": lambda r: "moved",
    "kept": lambda r: "kept",
    "critic: the tilt with the higher Q at the moved cell": lambda r: "kept" if r["q_kept"] > r["q_moved"] else "moved",
    "kept where the tilts differ by > 0.1 rad": lambda r: "kept" if r["tilt_diff"] > 0.1 else "moved",
    "kept where the 3x3 heights span > 10 mm": lambda r: "kept" if r["roughness_mm"] > 10 else "moved",
    "kept where depth is missing in the 5x5": lambda r: "kept" if r["missing_share"] > 0 else "moved",
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("seeds")
    p.add_argument("out")
    p.add_argument("--radius", type=float, default=0.022)
    args = p.parse_args()
    grasper = TiltProbe(args.checkpoint, args.radius)
    run_episodes(grasper, default_eval_env(), [int(s) for s in args.seeds.split(",")], progress=False)
    with open(args.out, "w") as f:
        for row in grasper.rows:
            f.write(json.dumps(row) + "\n")
    summarise(grasper.rows)


def summarise(rows: list[dict]) -> None:
    by_class = defaultdict(list)
    for row in rows:
        by_class[str(row["class"])].append(row)
    by_class["all"] = rows
    print("| class | picks | held [%] | seals plain / moved / kept [%] | "
          + " | ".join(RULES_TO_TRY) + " |")
    print("| --- " * (4 + len(RULES_TO_TRY)) + "|")
    for name, group in sorted(by_class.items()):
        seal = {k: 100 * np.mean([g[f"seal_{k}"] for g in group]) for k in ("plain", "moved", "kept")}
        ruled = [100 * np.mean([g["seal_" + rule(g)] for g in group]) for rule in RULES_TO_TRY.values()]
        print(f"| {name} | {len(group)} | {100 * np.mean([g.get('held', False) for g in group]):.1f} "
              f"| {seal['plain']:.1f} / {seal['moved']:.1f} / {seal['kept']:.1f} | " + " | ".join(f"{v:.1f}" for v in ruled) + " |")


if __name__ == "__main__":
    main()
