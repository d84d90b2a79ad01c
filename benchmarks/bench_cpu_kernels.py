"""What the AVX2 cap on torch's CPU kernels costs (lerobot_uncgrasp/reproducibility.py), and why it is there.

    .venv/bin/python benchmarks/bench_cpu_kernels.py                  # the shipped 14k policy, 96x128, CPU
    .venv/bin/python benchmarks/bench_cpu_kernels.py --rounds 5

Each round runs one worker process per kernel choice (UNCGRASP_CPU_KERNELS=avx2, then native), one after the other,
so that load from other processes hits both alike. A worker times a greedy decision (batch 1) and a learner step
(batch 12, dense targets), the medians of its repeats in CPU time (one thread), and saves its Q maps of a fixed batch. The table gives the
median over rounds and the ratio avx2 / native; then how far the two kernels' Q maps lie apart and how often their
argmax differs. On a machine without AVX-512 both choices are the same kernels (ratio ~1, no difference).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lerobot_uncgrasp.reproducibility import CPU_KERNEL_CAPS, CPU_KERNELS_ENV

CHECKPOINT = "pretrained/offline-mv-n3-96x128-mixed-14k"


def worker(checkpoint: str, repeats: int, q_out: Path) -> dict:
    import numpy as np
    import torch
    from bench_policy import scene  # benchmarks/ is the script's folder, so on sys.path

    from lerobot_uncgrasp.constants import TARGET_ACTION, TARGET_Q
    from lerobot_uncgrasp.policy import UncGraspPolicy, make_uncgrasp_pre_post_processors

    torch.set_num_threads(1)
    policy = UncGraspPolicy.from_pretrained(checkpoint).eval()
    preprocessor, _ = make_uncgrasp_pre_post_processors(policy.config)
    H, W = policy.config.map_height, policy.config.map_width
    one = {k: v[0] for k, v in scene(1, H, W).items()}  # unbatched, as a robot gives it
    g = torch.Generator().manual_seed(1)
    dense = {**scene(12, H, W), TARGET_Q: torch.rand(12, H, W, generator=g),
             TARGET_ACTION: (torch.rand(12, 2, H, W, generator=g) - 0.5) * 0.6}
    optimizer = policy.config.get_optimizer_preset().build(policy.get_optim_params())

    def decide():
        policy.reset()
        policy.select_action(preprocessor(dict(one)))

    def learn():
        policy.train()
        loss, _ = policy.forward(dense)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        policy.eval()

    times = {}
    for name, fn in (("decision", decide), ("learner step", learn)):
        fn()  # warm-up: the first call builds the kernels
        samples = []
        for _ in range(repeats):  # CPU time: on a machine shared with other jobs it tracks the work better than wall
            t = time.process_time()
            fn()
            samples.append((time.process_time() - t) * 1000.0)
        times[name] = statistics.median(samples)
    fresh = UncGraspPolicy.from_pretrained(checkpoint).eval()
    with torch.no_grad():
        q = fresh.greedy_q(scene(16, H, W))
    np.save(q_out, q.cpu().numpy())
    return {"times_ms": times, "capability": torch.backends.cpu.get_cpu_capability()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=CHECKPOINT)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--worker", choices=["avx2", "native"], help=argparse.SUPPRESS)
    parser.add_argument("--q_out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(worker(args.checkpoint, args.repeats, args.q_out)))
        return

    import numpy as np
    from tqdm import tqdm

    env = {k: v for k, v in os.environ.items() if k not in CPU_KERNEL_CAPS}
    results = {"avx2": [], "native": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in tqdm(range(args.rounds), desc="rounds"):
            for choice in results:
                cmd = [sys.executable, __file__, "--worker", choice, "--checkpoint", args.checkpoint,
                       "--repeats", str(args.repeats), "--q_out", f"{tmp}/{choice}.npy"]
                done = subprocess.run(cmd, env=dict(env, **{CPU_KERNELS_ENV: choice}, OMP_NUM_THREADS="1"),
                                      capture_output=True, text=True, check=True)
                results[choice].append(json.loads(done.stdout.splitlines()[-1]))
        q = {choice: np.load(f"{tmp}/{choice}.npy") for choice in results}
    print(f"\n{args.checkpoint}, one thread; ATen kernels: avx2 {results['avx2'][0]['capability']}, "
          f"native {results['native'][0]['capability']}")
    print("| work | avx2 [CPU ms] | native [CPU ms] | avx2 / native |\n| --- | --- | --- | --- |")
    for name in results["avx2"][0]["times_ms"]:
        a, n = (statistics.median(r["times_ms"][name] for r in results[c]) for c in ("avx2", "native"))
        print(f"| {name} | {a:.1f} | {n:.1f} | {a / n:.2f} |")
    a, n = q["avx2"].reshape(len(q["avx2"]), -1), q["native"].reshape(len(q["native"]), -1)
    finite = np.isfinite(a) & np.isfinite(n)
    gap = np.abs(a - n)[finite]
    flips = int((np.nanargmax(np.where(finite, a, -np.inf), axis=1) != np.nanargmax(np.where(finite, n, -np.inf), axis=1)).sum())
    print(f"\ngreedy Q maps of {len(a)} bin-like scenes: |avx2 - native| max {gap.max():.2e}, mean {gap.mean():.2e}; "
          f"argmax differs in {flips} of {len(a)}")


if __name__ == "__main__":
    main()
