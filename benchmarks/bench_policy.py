"""Benchmark of the uncgrasp policy: grasp-decision latency, training step, vectorised ensemble vs
N single agents run one after the other (in the same run), peak memory.

    .venv/bin/python benchmarks/bench_policy.py                # 96x128, N=3, batch 12, CPU
    .venv/bin/python benchmarks/bench_policy.py --device cuda

Timings are interleaved (ensemble, then sequential, repeatedly) so that load from other processes
hits both alike; the table gives the median and the best of the repeats, and ratios of medians.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import torch
from bench_train import OLD_TRUNK  # benchmarks/ is the script's folder, so on sys.path
from tqdm import tqdm

from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK, TARGET_ACTION, TARGET_Q
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors


def scene(batch_size: int, height: int, width: int) -> dict[str, torch.Tensor]:
    """A bin-like scene: a flat floor with random boxes, some pixels without depth."""
    g = torch.Generator().manual_seed(0)
    h = torch.zeros(batch_size, 1, height, width)
    for b in range(batch_size):
        for _ in range(8):
            r, c = torch.randint(0, height - 12, (2,), generator=g).tolist()
            h[b, 0, r : r + 12, c : c + 16] = torch.rand((), generator=g) * 0.1
    mask = (torch.rand(batch_size, 1, height, width, generator=g) > 0.05).float()
    return {OBS_COLOR: torch.rand(batch_size, 3, height, width, generator=g), OBS_HEIGHT: h * mask, OBS_MASK: mask}


def sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def timed(fn, device: str) -> tuple[float, float]:
    """(wall, CPU) milliseconds of one call. CPU time is this process's, all threads summed: on a
    machine shared with other jobs it tracks the work done better than wall time does."""
    sync(device)
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    sync(device)
    return (time.perf_counter() - wall) * 1000.0, (time.process_time() - cpu) * 1000.0


def peak_memory_mb(device: str) -> float:
    if device.startswith("cuda"):
        return torch.cuda.max_memory_allocated() / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=96)
    parser.add_argument("--width", type=int, default=128)
    parser.add_argument("--ensemble-size", type=int, default=3)
    parser.add_argument("--critic", default="mv", choices=["mv", "qr"])
    parser.add_argument("--batch-size", type=int, default=12, help="training batch (the paper: 12)")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's choice)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device, N = args.device, args.ensemble_size
    common = dict(map_height=args.height, map_width=args.width, critic=args.critic, device=device, augmentation=False)

    ensemble = UncGraspPolicy(UncGraspConfig(ensemble_size=N, **common)).to(device).eval()
    singles = [UncGraspPolicy(UncGraspConfig(ensemble_size=1, **common)).to(device).eval() for _ in range(N)]
    old = dict(common, **OLD_TRUNK)  # the trunk before issue 12's decision, as the baseline
    old_ensemble = UncGraspPolicy(UncGraspConfig(ensemble_size=N, **old)).to(device).eval()
    old_singles = [UncGraspPolicy(UncGraspConfig(ensemble_size=1, **old)).to(device).eval() for _ in range(N)]
    preprocessor, _ = make_uncgrasp_pre_post_processors(ensemble.config)
    one = {k: v[0] for k, v in scene(1, args.height, args.width).items()}  # unbatched, as a robot gives it
    train_batch = {k: v.to(device) for k, v in scene(args.batch_size, args.height, args.width).items()}
    train_batch[TARGET_Q] = torch.rand(args.batch_size, args.height, args.width, device=device)
    train_batch[TARGET_ACTION] = torch.zeros(args.batch_size, 2, args.height, args.width, device=device)

    def decide(policy):
        return lambda: policy.select_action(preprocessor(dict(one)))

    def decide_sequential(policies=singles):
        batch = preprocessor(dict(one))
        for policy in policies:
            policy.select_action(batch)

    optimizers = {id(p): p.config.get_optimizer_preset().build(p.get_optim_params()) for p in [ensemble, *singles]}

    def train_step(policy):
        def step():
            policy.train()
            loss, _ = policy.forward(train_batch)
            optimizers[id(policy)].zero_grad()
            loss.backward()
            optimizers[id(policy)].step()
        return step

    def train_sequential():
        for policy in singles:
            train_step(policy)()

    memory = {"start": peak_memory_mb(device)}
    cases = {
        "decision (preprocess + predict_maps + select), B=1": (decide(ensemble), decide_sequential),
        "decision, former trunk [16, 32, 48, 64], B=1": (decide(old_ensemble), lambda: decide_sequential(old_singles)),
        f"train step (forward + backward + Adam), B={args.batch_size}": (train_step(ensemble), train_sequential),
    }
    results = {}
    for name, (vectorised, sequential) in cases.items():
        for _ in range(3):  # warm-up
            vectorised()
            sequential()
        times = {"vectorised": [], "sequential": []}
        repeats = args.repeats if "decision" in name else max(3, args.repeats // 4)
        for _ in tqdm(range(repeats), desc=name, leave=False):
            times["vectorised"].append(timed(vectorised, device))
            times["sequential"].append(timed(sequential, device))
        times = {k: {"wall": [w for w, _ in v], "cpu": [c for _, c in v]} for k, v in times.items()}
        results[name] = times
        memory[name] = peak_memory_mb(device)

    print(f"\nuncgrasp policy benchmark: {args.height}x{args.width} maps, N={N}, critic={args.critic}, "
          f"device={device}, torch threads={torch.get_num_threads()}, params per agent="
          f"{sum(p.numel() for p in singles[0].parameters()):,}")
    print(f"{'case':52s} {'clock':5s} {'vectorised N':>22s} {'N sequential agents':>22s} {'ratio':>6s}")
    print(f"{'':58s} {'median / best [ms]':>22s} {'median / best [ms]':>22s}")
    for name, times in results.items():
        for clock in ("wall", "cpu"):
            v, s = times["vectorised"][clock], times["sequential"][clock]
            ratio = statistics.median(v) / statistics.median(s)
            print(f"{name:52s} {clock:5s} {statistics.median(v):12.1f} / {min(v):7.1f} {statistics.median(s):12.1f} / {min(s):7.1f} {ratio:6.2f}")
    label = "peak CUDA memory allocated" if device.startswith("cuda") else "peak process RSS"
    print(f"{label}: at start {memory['start']:.0f} MiB, " + ", ".join(
        f"after {k.split(' (')[0]} {v:.0f} MiB" for k, v in memory.items() if k != "start"))


if __name__ == "__main__":
    main()
