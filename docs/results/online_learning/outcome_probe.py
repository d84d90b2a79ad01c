"""Where a trained critic has learnt its grasps' outcomes: at the executed cell only, or on the patch around it?

    OMP_NUM_THREADS=1 .venv/bin/python docs/results/online_learning/outcome_probe.py RUN/replay/actor_00 CHECKPOINT \
        [CHECKPOINT ...] [--last 200] > probe.md

On the last `--last` grasps of an online run's replay (read only), the transitions its final checkpoints trained on, and for
each checkpoint: the mean Q at the executed cell, the best Q among the other cells within 2 cells and within the
cup's radius (`retry_exclusion_radius`), and the best Q of the map, for failed and held grasps apart. A
critic that learnt a failure only at its cell shows a low Q there and a high one beside it.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.datasets.episodes import load_grasp_attempts
from lerobot_uncgrasp.online.policies import make_processors
from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("replay")
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--last", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    attempts = load_grasp_attempts(args.replay)[-args.last:]
    print("| checkpoint | outcome | n | Q at the cell | best Q within 2 cells | best Q within the cup radius | best Q of the map |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for ck in args.checkpoints:
        policy = UncGraspPolicy.from_pretrained(ck).eval()
        H, W = policy.config.map_height, policy.config.map_width
        preprocessor, _ = make_processors(policy.config, ck)
        cup = policy.config.retry_exclusion_radius / policy.grid.cell_size
        rows, cols = torch.meshgrid(torch.arange(H), torch.arange(W), indexing="ij")
        by_outcome: dict[str, list] = {"failed": [], "held": []}
        for attempt in attempts:
            maps = attempt.maps.policy_arrays()
            batch = preprocessor({k: torch.from_numpy(np.array(maps[k][None])) for k in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)})
            q = policy.predict_maps(batch)["q"][0]
            valid = batch[OBS_MASK][0, 0] > 0.5
            r, c = (int(v) for v in attempt.pixel)
            d2 = (rows - r) ** 2 + (cols - c) ** 2
            near, disc = valid & (d2 > 0) & (d2 <= 4), valid & (d2 > 0) & (d2 <= cup**2)
            by_outcome["held" if attempt.success else "failed"].append(
                (float(q[r, c]), float(q[near].max()) if near.any() else np.nan,
                 float(q[disc].max()) if disc.any() else np.nan, float(q[valid].max())))
        for outcome, values in by_outcome.items():
            a = np.array(values)
            print(f"| {ck} | {outcome} | {len(a)} | " + " | ".join(f"{np.nanmean(a[:, k]):.3f}" for k in range(4)) + " |")


if __name__ == "__main__":
    main()
