"""Does training on random crops (`--policy.dense_crop`) give an offline policy as good as the whole map?

    .venv/bin/python benchmarks/compare_dense_crop.py --train_root=DS --heldout_root=DS2 --crop 24 32 --steps 400

Trains the same initial policy twice on the same batches (same seeds, with augmentation), once on
the whole map and once on crops, then scores both on held-out scenes on their full maps (eval mode):
the label Q at the pixel the greedy policy picks (higher is better: what a grasp decision gets), the
Q error and the tilt error against the labels on labelled cells, and the seconds per step (CPU time
of this process, so other jobs on the machine distort it less). Writes JSON with --output.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import torch

from lerobot_uncgrasp.constants import OBS_HEIGHT, OBS_MASK, PRETRAINING_FRAME_KEYS, TARGET_ACTION, TARGET_Q


def load(root: str) -> dict[str, torch.Tensor]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/compare", root=root)
    items = [ds[i] for i in range(len(ds))]
    return {k: torch.stack([it[k] for it in items]) for k in PRETRAINING_FRAME_KEYS}


def train(frames, steps: int, batch_size: int, crop, ensemble_size: int, seed: int):
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    H, W = frames[OBS_HEIGHT].shape[-2:]
    cfg = UncGraspConfig(map_height=H, map_width=W, ensemble_size=ensemble_size, dense_crop=crop, device="cpu")
    torch.manual_seed(seed)
    policy = UncGraspPolicy(cfg).train()
    pre, _ = make_uncgrasp_pre_post_processors(cfg)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    g = torch.Generator().manual_seed(seed)
    cpu = 0.0
    for _ in range(steps):
        idx = torch.randint(0, len(frames[OBS_HEIGHT]), (batch_size,), generator=g)
        batch = pre({k: v[idx] for k, v in frames.items()})
        t = time.process_time()
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.grad_clip_norm)
        optimizer.step()
        cpu += time.process_time() - t
    return policy, pre, cpu / steps


@torch.no_grad()
def score(policy, pre, frames) -> dict[str, float]:
    policy.eval()
    picked, q_err, tilt_err, n = [], [], [], len(frames[OBS_HEIGHT])
    for start in range(0, n, 8):
        batch = pre({k: v[start:start + 8] for k, v in frames.items()})
        maps = policy.predict_maps(batch)
        mask = batch[OBS_MASK][:, 0] > 0.5
        target_q, labelled = batch[TARGET_Q], mask
        flat = torch.where(mask, maps["q"], torch.full_like(maps["q"], -torch.inf)).flatten(1)
        picked.append(target_q.flatten(1).gather(1, flat.argmax(dim=1, keepdim=True))[:, 0])
        q_err.append((maps["q"] - target_q).abs()[labelled])
        tilt_err.append((maps["action_map"] - batch[TARGET_ACTION]).norm(dim=1)[labelled])
    return {"label_q_at_greedy_pick": float(torch.cat(picked).mean()),
            "q_abs_error": float(torch.cat(q_err).mean()),
            "tilt_error_rad": float(torch.cat(tilt_err).mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train_root", required=True)
    ap.add_argument("--heldout_root", required=True)
    ap.add_argument("--crop", type=int, nargs=2, required=True)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--batch_size", type=int, default=12)
    ap.add_argument("--ensemble_size", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=["full", "crop"], default=None, help="train one of the two (run both in parallel)")
    ap.add_argument("--output", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    train_frames, heldout = load(args.train_root), load(args.heldout_root)
    result = {"train_frames": len(train_frames[OBS_HEIGHT]), "heldout_frames": len(heldout[OBS_HEIGHT]),
              "map": list(train_frames[OBS_HEIGHT].shape[-2:]), "steps": args.steps, "crop_size": args.crop}
    for name, crop in (("full", None), ("crop", list(args.crop))):
        if args.only and name != args.only:
            continue
        policy, pre, seconds = train(train_frames, args.steps, args.batch_size, crop, args.ensemble_size, args.seed)
        result[name] = {"cpu_seconds_per_step": seconds, **score(policy, pre, heldout)}
        print(name, json.dumps(result[name]), flush=True)
    if "full" in result and "crop" in result:
        result["crop_over_full_cpu_time"] = result["crop"]["cpu_seconds_per_step"] / result["full"]["cpu_seconds_per_step"]
    print(json.dumps(result, indent=2))
    if args.output:
        with open(args.output, "w") as f:
            json.dump(result, f, indent=2, default=lambda v: None if isinstance(v, float) and math.isnan(v) else v)


if __name__ == "__main__":
    main()
