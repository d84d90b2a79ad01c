"""What the pick centring does per object class: at each greedy pick of a centring checkpoint, the class of the
object under the ranked pixel and under the executed one, how far the pick moved, the share of the centring disc
without depth, and whether the grasp held. A measurement for the lead that the centring costs on clear objects.

    .venv/bin/python docs/results/pick_centring/probe.py CHECKPOINT SEEDS [--radius 0.022]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np

from lerobot_uncgrasp.eval.run import PolicyGrasper, default_eval_env, run_episodes

RULES = {"min_grasp_q": 0.1, "retry_area_radius": 0.045}


class CentringProbe(PolicyGrasper):
    """A centring checkpoint with the shipped greedy rules, one row per pick in `rows`, completed by the outcome.
    `radius` None keeps the checkpoint's own `pick_centring_radius`."""

    def __init__(self, path: str, radius: float | None, **overrides):
        super().__init__(path)
        centring = {} if radius is None else {"pick_centring_radius": radius}
        for name, value in {**RULES, **centring, **overrides}.items():
            setattr(self.policy.config, name, value)
        self.rows: list[dict] = []

    def outcome(self, scene_seed: int, info: dict) -> None:
        super().outcome(scene_seed, info)
        if self.rows and "held" not in self.rows[-1]:
            self.rows[-1].update(held=bool(info.get("grasp_success", False)), scene=int(scene_seed))


class ProbedGrasper(CentringProbe):

    def act(self, env):
        action = super().act(env)
        if action is None:
            return None
        scene, maps = env.unwrapped.scene, env.unwrapped.last_maps
        grid, sel = scene.grid, self.policy.last_selection
        (r, c), (r0, c0) = sel["pixel"][0].tolist(), sel["ranked_pixel"][0].tolist()
        k = self.policy.config.pick_centring_radius / grid.cell_size
        rows, cols = np.indices(maps.mask.shape)
        disc = np.hypot(rows - r0, cols - c0) <= k
        x0, y0 = grid.pixel_to_xy(r0, c0)
        ranked = np.array([x0, y0, grid.floor_z + maps.height[r0, c0], *action[3:]])
        self.rows.append({"ranked_class": scene.object_class_of(scene.target_object(ranked)),
                          "class": scene.object_class_of(scene.target_object(action)),
                          "moved_cells": float(np.hypot(r - r0, c - c0)),
                          "missing_share": float(1.0 - maps.mask[disc].mean()),
                          "height_mm": float(1000 * maps.height[r0, c0])})
        return action


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("seeds")
    p.add_argument("--radius", type=float, default=0.022)
    args = p.parse_args()
    grasper = ProbedGrasper(args.checkpoint, args.radius)
    run_episodes(grasper, default_eval_env(), [int(s) for s in args.seeds.split(",")], progress=False)
    by_class = defaultdict(list)
    for row in grasper.rows:
        by_class[row["ranked_class"]].append(row)
    print("| class under the ranked pixel | picks | held [%] | moved [cells, mean] | moved onto another class [%] "
          "| disc without depth [%, mean] | ranked height [mm, median] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, rows in sorted(by_class.items(), key=lambda kv: str(kv[0])):
        held = [r.get("held", False) for r in rows]
        print(f"| {name} | {len(rows)} | {100 * np.mean(held):.1f} | {np.mean([r['moved_cells'] for r in rows]):.2f} "
              f"| {100 * np.mean([r['class'] != r['ranked_class'] for r in rows]):.1f} "
              f"| {100 * np.mean([r['missing_share'] for r in rows]):.1f} "
              f"| {np.median([r['height_mm'] for r in rows]):.0f} |")
    print(json.dumps({"picks": len(grasper.rows)}))


if __name__ == "__main__":
    main()
