"""Dataset generation speed: scenes/s of `uncgrasp-make-dataset`, where the time goes, and the
speed of the shared projection `perception.project_to_grid` against its first version.

    MUJOCO_GL=egl python benchmarks/bench_dataset.py --num_scenes=10
    MUJOCO_GL=egl python benchmarks/bench_dataset.py --num_scenes=10 --camera_width=320 --camera_height=240

Stage timings come from running the generator's own steps one by one on the twin; the
end-to-end figure is `make_dataset` itself (journal, commits, LeRobot encoding included) into a
temporary folder. The projection baseline is the lead's first `project_to_grid` (torch
scatter_reduce over freshly back-projected points), kept here verbatim, on the same frames.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from lerobot_uncgrasp.cell.spec import CameraSpec
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.datasets.labels import heuristic_labels
from lerobot_uncgrasp.datasets.make_dataset import (
    MakeDatasetConfig,
    empty_bin_background,
    make_dataset,
    make_twin,
    scene_frame,
    scene_num_objects,
    scene_seed,
)
from lerobot_uncgrasp.perception import TopDownMaps, project_to_grid


def baseline_project_to_grid(color: np.ndarray, depth: np.ndarray, camera: CameraSpec, grid: WorkspaceGrid) -> TopDownMaps:
    """The first version of `project_to_grid` (commit 1f0a969), the speed baseline."""
    d = depth.astype(np.float32, copy=False).ravel()
    valid = np.isfinite(d) & (d >= camera.depth_min) & (d <= camera.depth_max)
    pix = np.flatnonzero(valid)
    z = d[pix]
    v, u = np.divmod(pix, camera.width)
    pts_cam = np.stack([(u - camera.cx) * z / camera.fx, (v - camera.cy) * z / camera.fy, z], axis=1)
    T = camera.T_base_camera
    pts = pts_cam @ T[:3, :3].T.astype(np.float32) + T[:3, 3].astype(np.float32)
    H, W = grid.shape
    rows, cols = grid.xy_to_pixel(pts[:, 0], pts[:, 1])
    rows, cols = np.floor(rows + 0.5).astype(np.int64), np.floor(cols + 0.5).astype(np.int64)
    inside = (rows >= 0) & (rows < H) & (cols >= 0) & (cols < W)
    cell = torch.from_numpy(rows[inside] * W + cols[inside])
    zz = torch.from_numpy((pts[inside, 2] - grid.floor_z).astype(np.float32))
    top = torch.full((H * W,), -torch.inf).scatter_reduce(0, cell, zz, reduce="amax", include_self=True)
    mask = torch.isfinite(top)
    height = torch.where(mask, top, torch.zeros(()))
    is_top = zz >= top[cell]
    rgb = torch.zeros((H * W, 3), dtype=torch.uint8)
    rgb[cell[is_top]] = torch.from_numpy(color.reshape(-1, 3)[pix[inside]][is_top.numpy()])
    return TopDownMaps(rgb.reshape(H, W, 3).numpy(), height.reshape(H, W).numpy().astype(np.float32), mask.reshape(H, W).numpy())


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num_scenes", type=int, default=10)
    ap.add_argument("--camera_width", type=int, default=None)
    ap.add_argument("--camera_height", type=int, default=None)
    ap.add_argument("--projection_repeats", type=int, default=20)
    ap.add_argument("--output", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)  # as the uncgrasp-make-dataset CLI does

    cfg = MakeDatasetConfig(num_scenes=args.num_scenes, camera_width=args.camera_width, camera_height=args.camera_height,
                            commit_every=10)
    twin = make_twin(cfg)
    stages = {"reset_and_settle": [], "render": [], "project": [], "labels": [], "frame_total": []}
    frames = []
    try:
        twin.reset(seed=scene_seed(cfg.seed, 0), num_objects=cfg.min_objects)
        background = empty_bin_background(twin)
        for i in range(args.num_scenes):
            t0 = time.perf_counter()
            twin.reset(seed=scene_seed(cfg.seed, i), object_set=cfg.object_set,
                       num_objects=scene_num_objects(cfg.seed, i, cfg.min_objects, cfg.max_objects))
            t1 = time.perf_counter()
            color, depth = twin.render()
            t2 = time.perf_counter()
            maps = project_to_grid(color, depth, twin.camera, twin.grid)
            t3 = time.perf_counter()
            heuristic_labels(maps, twin.grid.cell_size, background, cfg.labels)
            t4 = time.perf_counter()
            scene_frame(i, 0, twin.objects_remaining, color, depth, twin.camera, twin.grid, background, cfg.labels, True)
            t5 = time.perf_counter()
            for key, dt in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
                stages[key].append(dt)
            frames.append((color, depth))
        camera, grid = twin.camera, twin.grid
    finally:
        twin.close()

    result = {
        "camera": [camera.width, camera.height], "grid": list(grid.shape), "num_scenes": args.num_scenes,
        "stage_mean_s": {k: float(np.mean(v)) for k, v in stages.items()},
    }
    color, depth = frames[0]
    new = _best_of(lambda: project_to_grid(color, depth, camera, grid), args.projection_repeats)
    old = _best_of(lambda: baseline_project_to_grid(color, depth, camera, grid), args.projection_repeats)
    a, b = project_to_grid(color, depth, camera, grid), baseline_project_to_grid(color, depth, camera, grid)
    result["project_to_grid"] = {
        "ms": 1000 * new, "baseline_ms": 1000 * old, "speedup_vs_baseline": old / new,
        "same_mask": bool(np.array_equal(a.mask, b.mask)), "max_height_diff_m": float(np.abs(a.height - b.height).max()),
    }
    print(json.dumps(result, indent=2), flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        cfg.root = str(Path(tmp) / "ds")
        t0 = time.perf_counter()
        make_dataset(cfg)
        seconds = time.perf_counter() - t0
    result["end_to_end"] = {"seconds": seconds, "scenes_per_s": args.num_scenes / seconds}
    print(json.dumps(result, indent=2))
    if args.output:
        Path(args.output).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
