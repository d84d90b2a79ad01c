"""What the live view (`--display_data=true`, `lerobot_uncgrasp.viz.live_view`) costs per grasp, against
the display off in the same run.

    .venv/bin/python benchmarks/bench_live_view.py                       # the policy's default 96 x 128 maps
    .venv/bin/python benchmarks/bench_live_view.py --map_height 24 --map_width 32 --record_repeats 2

1. decision: per grasp, the policy's own decision (`select_action` on a preprocessed batch: what every
   grasp costs with the display off) against the live view's `log_decision` + `log_outcome` (the Rerun
   logging, into a .rrd file, of the maps and of the reward and uncertainty maps the policy kept from
   that decision), alternating, on random maps of the given size; also the recording's bytes per grasp.
2. record: `uncgrasp-record` on the twin (small network, 160 x 120 camera, the same map size), the same
   bin with the display off and on, alternating, after one untimed pair (`--record_repeats` pairs; the
   decisions are the same, so the grasps are): the whole run's time and the difference per grasp.
   Setup (building the twin, loading the policy) is in both.

Times are medians of wall clock and of the process's CPU time (which counts Rerun's writer threads
too); on a loaded machine the CPU times are the ones to read. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from lerobot_uncgrasp.perception.topdown import TopDownMaps  # noqa: E402
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors  # noqa: E402
from lerobot_uncgrasp.viz.live_view import LiveView, LiveViewTarget  # noqa: E402


def random_maps(H: int, W: int, rng: np.random.Generator) -> TopDownMaps:
    mask = rng.uniform(size=(H, W)) > 0.1
    height = (rng.uniform(0.0, 0.15, (H, W)) * mask).astype(np.float32)
    return TopDownMaps(color=rng.integers(0, 256, (H, W, 3), dtype=np.uint8), height=height, mask=mask)


def timed(fn) -> tuple[float, float]:
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def bench_decision(H: int, W: int, grasps: int, work: Path) -> dict:
    config = UncGraspConfig(map_height=H, map_width=W, device="cpu", exploration="ucb", ucb_ratio=1.0)
    policy = UncGraspPolicy(config).eval()
    pre, post = make_uncgrasp_pre_post_processors(config)
    rng = np.random.default_rng(0)
    scenes = [random_maps(H, W, rng) for _ in range(8)]
    batches = [pre(m.to_policy_batch()) for m in scenes]
    path = work / "decision.rrd"
    view = LiveView(LiveViewTarget("00000000-0000-4000-8000-000000000000", path=path))
    decide, show = [], []
    for i in range(grasps + 2):  # the first two warm up both
        batch, seen = batches[i % len(batches)], scenes[i % len(batches)]
        with torch.no_grad():
            wall, cpu = timed(lambda b=batch: policy.select_action(b, explore=True))
        action = np.asarray(post(policy.select_action(batch, explore=True)), dtype=np.float32).reshape(-1)[:5]
        selection = dict(policy.last_selection)

        def log(m=seen, s=selection, a=action, step=i):
            view.log_decision(policy, m, s, a, step=step)
            view.log_outcome(bool(step % 3 == 0))

        shown = timed(log)
        if i >= 2:
            decide.append((wall, cpu))
            show.append(shown)
    view.close()
    med = lambda rows, k: statistics.median(r[k] for r in rows)  # noqa: E731
    return {
        "maps": [H, W],
        "grasps": grasps,
        "decision_ms": 1e3 * med(decide, 0),
        "decision_cpu_ms": 1e3 * med(decide, 1),
        "live_view_ms": 1e3 * med(show, 0),
        "live_view_cpu_ms": 1e3 * med(show, 1),
        "live_view_over_decision": med(show, 0) / med(decide, 0),
        "rrd_bytes_per_grasp": path.stat().st_size / (grasps + 2),
    }


def bench_record(H: int, W: int, repeats: int, attempts: int, work: Path) -> dict:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from checkpoints import save_untrained_checkpoint

    from lerobot_uncgrasp.cell.spec import load_cell
    from lerobot_uncgrasp.robot.config import FrankaSuctionCellSimConfig
    from lerobot_uncgrasp.robot.record import RecordGraspsConfig, record_grasps

    small = dict(map_height=H, map_width=W, device="cpu", trunk_channels=[8, 16, 16], trunk_blocks=1, head_hidden=16)
    policy_dir = save_untrained_checkpoint(UncGraspConfig(**small), work / "policy")
    cell = work / "cell"
    shutil.copytree(load_cell().directory, cell)
    runs = {False: [], True: []}
    attempts_seen = set()
    for r in range(-1, repeats):  # r = -1: one untimed pair first (imports, caches, the first twin)
        for display in (False, True) if r % 2 == 0 else (True, False):
            name = f"{'on' if display else 'off'}{r + 1}"
            robot = FrankaSuctionCellSimConfig(cell=str(cell), map_height=H, map_width=W, num_objects=attempts + 2, seed=5,
                                               camera_width=160, camera_height=120, calibration_dir=work / "calib",
                                               include_camera_frames=False)
            cfg = RecordGraspsConfig(robot=robot, policy_path=str(policy_dir), repo_id="local/bench", root=str(work / name),
                                     num_bins=1, attempts_per_bin=attempts, display_data=display,
                                     display_path=str(work / f"{name}.rrd") if display else None)
            t, c = time.perf_counter(), time.process_time()
            stats = record_grasps(cfg)
            if r >= 0:
                runs[display].append((time.perf_counter() - t, time.process_time() - c, stats["attempts"]))
                attempts_seen.add(stats["attempts"])
    off, on = (statistics.median(w for w, _, _ in runs[d]) for d in (False, True))
    off_cpu, on_cpu = (statistics.median(c for _, c, _ in runs[d]) for d in (False, True))
    grasps = max(attempts_seen)
    return {
        "maps": [H, W],
        "repeats": repeats,
        "grasps_per_run": sorted(attempts_seen),
        "run_off_s": off,
        "run_on_s": on,
        "run_on_over_off": on / off,
        "run_cpu_on_over_off": on_cpu / off_cpu,
        "overhead_per_grasp_ms": 1e3 * (on - off) / grasps,
        "overhead_per_grasp_cpu_ms": 1e3 * (on_cpu - off_cpu) / grasps,
        "run_off_per_grasp_ms": 1e3 * off / grasps,
        "run_off_per_grasp_cpu_ms": 1e3 * off_cpu / grasps,
        "runs": {("on" if d else "off"): [list(r) for r in v] for d, v in runs.items()},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--map_height", type=int, default=96)
    p.add_argument("--map_width", type=int, default=128)
    p.add_argument("--grasps", type=int, default=30, help="decisions timed in part 1")
    p.add_argument("--record_repeats", type=int, default=2, help="off/on pairs of part 2 (0: skip it)")
    p.add_argument("--record_attempts", type=int, default=8)
    args = p.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        out = {"decision": bench_decision(args.map_height, args.map_width, args.grasps, Path(tmp))}
        if args.record_repeats > 0:
            out["record"] = bench_record(args.map_height, args.map_width, args.record_repeats, args.record_attempts,
                                         Path(tmp))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
