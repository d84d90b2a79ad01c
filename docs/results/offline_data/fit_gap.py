"""Does an offline checkpoint fit the frames it trained on better than fresh frames of the same kind?

    .venv/bin/python docs/results/offline_data/fit_gap.py CHECKPOINT DATASET --ranges 0:150 300:450

Scores CHECKPOINT (a pretrained_model folder) on index ranges of an `uncgrasp-make-dataset` folder with
docs/results/offline_fit/sweep.py's `score` (pick = label Q at the greedy pick / the frame's best label Q;
pick95 = share of frames whose pick reaches 0.95 of the best; peak_bias = mean Q - label where the label
exceeds 0.7), plus `abs_err` = mean |Q - label| over the valid pixels. One JSON line per range (and per
`--greedy_rotations` value: pick and abs_err then use the quarter-turn-averaged Q a greedy decision ranks by).
`--blur_height` scores it again on height maps blurred as training's sub-cell rigid motions blur them (bilinear
resampling; here a [1/4, 1/2, 1/4] kernel along each axis over the valid cells), the targets unchanged: whether the
policy reads the sharp maps of evaluation as well as the resampled ones it trained on.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1] / "offline_fit"))
sys.path.insert(0, str(HERE.parents[3] / "benchmarks"))
from sweep import score  # noqa: E402

from lerobot_uncgrasp.constants import OBS_HEIGHT, OBS_MASK, PRETRAINING_FRAME_KEYS  # noqa: E402
from lerobot_uncgrasp.policy import UncGraspPolicy, make_uncgrasp_pre_post_processors  # noqa: E402


def blurred_heights(frames: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The frames with heights (B, 1, H, W) blurred by [1/4, 1/2, 1/4] per axis over valid cells (invalid ones stay 0)."""
    kernel = torch.tensor([0.25, 0.5, 0.25])
    kernel = (kernel[:, None] * kernel[None, :])[None, None]
    valid = frames[OBS_MASK].float()
    height = frames[OBS_HEIGHT].float()
    weight = torch.nn.functional.conv2d(valid, kernel, padding=1)
    blurred = torch.nn.functional.conv2d(height * valid, kernel, padding=1) / weight.clamp_min(1e-6)
    return {**frames, OBS_HEIGHT: torch.where(valid > 0.5, blurred, torch.zeros_like(blurred)).to(frames[OBS_HEIGHT].dtype)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("dataset")
    ap.add_argument("--ranges", nargs="+", required=True, help="START:STOP index ranges of the dataset")
    ap.add_argument("--blur_height", action="store_true", help="also score on resampling-blurred height maps")
    ap.add_argument("--greedy_rotations", type=int, nargs="+", default=[1],
                    help="score the pick of each of these quarter-turn averages (the policy's greedy_rotations)")
    args = ap.parse_args()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    policy = UncGraspPolicy.from_pretrained(args.checkpoint).eval()
    pre, _ = make_uncgrasp_pre_post_processors(policy.config)
    ds = LeRobotDataset("local/fit_gap", root=args.dataset)
    for span in args.ranges:
        lo, hi = (int(s) for s in span.split(":"))
        items = [ds[i] for i in range(lo, min(hi, len(ds)))]
        frames = {k: torch.stack([it[k] for it in items]) for k in PRETRAINING_FRAME_KEYS}
        for rotations in args.greedy_rotations:
            policy.config.greedy_rotations = rotations
            row = {"checkpoint": args.checkpoint, "range": span, "frames": len(items), "greedy_rotations": rotations,
                   **score(policy, pre, frames)}
            print(json.dumps(row), flush=True)
        if args.blur_height:
            blurred = blurred_heights(frames)
            print(json.dumps({**row, "height": "blurred", **score(policy, pre, blurred)}), flush=True)


if __name__ == "__main__":
    main()
