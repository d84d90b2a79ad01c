"""Where the vectorised ensemble's dense step spends its time, against N one-agent steps (issue 12's 0.8x target).

    .venv/bin/python benchmarks/profile_ensemble_step.py                  # 96x128, batch 12, N = 3, 64x64 crops, 1 thread
    .venv/bin/python benchmarks/profile_ensemble_step.py --output docs/results/speed/profile_ensemble_step.md

Runs `bench_train.py`'s dense/crop/blocks1 (the vectorised N-member step of the shipped 1-block trunk) and
dense/crop/agent/blocks1 (one agent) under torch.profiler, and prints per operator the self CPU time of one
vectorised step against N one-agent steps, largest first: the operators whose ratio is above 1 are where the
vectorised step loses, the total ratio is bench_train's "vectorised / N sequential agents".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_train import add_step_arguments, dense_batch, make_step  # noqa: E402


def self_cpu_per_step(step, steps: int) -> dict[str, float]:
    """Self CPU seconds per step of each operator, over `steps` profiled steps after two warm-up steps."""
    step(), step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(steps):
            step()
    return {e.key: e.self_cpu_time_total / 1e6 / steps for e in prof.key_averages()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_step_arguments(ap)
    ap.add_argument("--crop", type=int, default=64)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--rows", type=int, default=12)
    ap.add_argument("--output", default=None, help="also write the table here (Markdown)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    N, crop = args.ensemble_size, dict(dense_crop=[args.crop, args.crop], trunk_blocks=1)
    batch = dense_batch(args.batch_size, args.height, args.width)
    vectorised = self_cpu_per_step(make_step(batch, channels_last=False, ensemble_size=N, **crop), args.steps)
    agent = self_cpu_per_step(make_step(batch, ensemble_size=1, bootstrap="none", **crop), args.steps)
    total_v, total_a = sum(vectorised.values()), N * sum(agent.values())
    names = sorted(set(vectorised) | set(agent), key=lambda k: -max(vectorised.get(k, 0.0), N * agent.get(k, 0.0)))
    lines = [f"{args.height}x{args.width} maps, batch {args.batch_size}, {args.crop}x{args.crop} crops, 1-block trunk, "
             f"{args.threads} thread(s), self CPU ms per step (mean of {args.steps})", "",
             f"| operator | vectorised N = {N} | {N} one-agent steps | ratio |", "| --- | --- | --- | --- |"]
    for name in names[:args.rows]:
        v, a = vectorised.get(name, 0.0), N * agent.get(name, 0.0)
        lines.append(f"| {name} | {1e3 * v:.1f} | {1e3 * a:.1f} | {v / a:.2f} |" if a else f"| {name} | {1e3 * v:.1f} | 0 | - |")
    lines.append(f"| **all operators** | **{1e3 * total_v:.1f}** | **{1e3 * total_a:.1f}** | **{total_v / total_a:.2f}** |")
    text = "\n".join(lines)
    print(text)
    if args.output:
        Path(args.output).write_text(text + "\n")


if __name__ == "__main__":
    main()
