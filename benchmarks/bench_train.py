"""Offline training speed of the uncgrasp policy: steps/s at batch 12 and peak memory.

    python benchmarks/bench_train.py                       # the full 96x128 maps, N = 3, mv and qr
    python benchmarks/bench_train.py --dataset_root=outputs/datasets/uncgrasp_pretrain_regular

One step is what `lerobot-train` does per batch on the model side: forward (with augmentation)
and backward through all agents, gradient clipping, one Adam step. Batches come from a dataset
made by `uncgrasp-make-dataset` when `--dataset_root` is given (their loading is timed apart),
else from random maps of the right shapes. Ratios are against an N = 1 mv agent without
augmentation measured in the same run, so they stay comparable across machines.
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import torch

from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK, TARGET_ACTION, TARGET_MASK, TARGET_Q

KEYS = (OBS_COLOR, OBS_HEIGHT, OBS_MASK, TARGET_Q, TARGET_ACTION, TARGET_MASK)


def random_batch(batch_size: int, H: int, W: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    height = torch.rand(batch_size, 1, H, W, generator=g) * 0.08
    return {
        OBS_COLOR: torch.rand(batch_size, 3, H, W, generator=g),
        OBS_HEIGHT: height,
        OBS_MASK: (torch.rand(batch_size, 1, H, W, generator=g) > 0.05).float(),
        TARGET_Q: torch.rand(batch_size, H, W, generator=g),
        TARGET_ACTION: (torch.rand(batch_size, 2, H, W, generator=g) - 0.5) * 0.6,
        TARGET_MASK: torch.ones(batch_size, H, W),
    }


def dataset_batches(root: str, batch_size: int, n: int) -> tuple[list[dict], float]:
    """n batches read through LeRobotDataset, and the mean seconds to load one item."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/bench", root=root)
    t0 = time.perf_counter()
    items = [ds[i % len(ds)] for i in range(batch_size * n)]
    per_item = (time.perf_counter() - t0) / len(items)
    batches = [{k: torch.stack([it[k] for it in items[b * batch_size:(b + 1) * batch_size]]) for k in KEYS} for b in range(n)]
    return batches, per_item


def time_training(batches, steps: int, warmup: int, device: str, **config) -> dict:
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    H, W = batches[0][OBS_HEIGHT].shape[-2:]
    cfg = UncGraspConfig(map_height=H, map_width=W, device=device, **config)
    torch.manual_seed(0)
    policy = UncGraspPolicy(cfg).to(device).train()
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    params = [p for group in policy.get_optim_params() for p in group["params"]]
    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()

    def step(batch):
        batch = {k: v.to(device) for k, v in batch.items()}
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip_norm)
        optimizer.step()
        return float(loss.detach())

    for i in range(warmup):
        step(batches[i % len(batches)])
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for i in range(steps):
        loss = step(batches[i % len(batches)])
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    seconds = (time.perf_counter() - t0) / steps
    out = {"seconds_per_step": seconds, "steps_per_s": 1.0 / seconds, "last_loss": loss,
           "num_params": sum(p.numel() for p in params)}
    if device.startswith("cuda"):
        out["peak_gpu_mib"] = torch.cuda.max_memory_allocated() / 2**20
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset_root", default=None)
    ap.add_argument("--batch_size", type=int, default=12)
    ap.add_argument("--height", type=int, default=96)
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--output", default=None, help="also write the results as JSON here")
    args = ap.parse_args()

    result = {"device": args.device, "batch_size": args.batch_size, "torch_threads": torch.get_num_threads()}
    if args.dataset_root:
        batches, per_item = dataset_batches(args.dataset_root, args.batch_size, 2)
        result["data_seconds_per_item"] = per_item
        result["data_seconds_per_batch"] = per_item * args.batch_size
    else:
        batches = [random_batch(args.batch_size, args.height, args.width, s) for s in range(2)]
    result["map_shape"] = list(batches[0][OBS_HEIGHT].shape[-2:])
    runs = {
        "baseline_mv_N1_no_aug": {"critic": "mv", "ensemble_size": 1, "augmentation": False},
        "mv_N3": {"critic": "mv", "ensemble_size": 3},
        "qr_N3_K10": {"critic": "qr", "ensemble_size": 3, "num_quantiles": 10},
    }
    for name, config in runs.items():
        result[name] = time_training(batches, args.steps, args.warmup, args.device, **config)
        print(name, json.dumps(result[name]), flush=True)
    base = result["baseline_mv_N1_no_aug"]["seconds_per_step"]
    result["ratio_vs_baseline"] = {k: result[k]["seconds_per_step"] / base for k in runs}
    result["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(result, indent=2))
    if args.output:
        with open(args.output, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
