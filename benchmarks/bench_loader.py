"""The loader's cost per pretraining frame: LeRobotDataset.__getitem__ on the dataset as uncgrasp now
writes it, against the same frames with the "target.mask" plane that datasets made before 2026-12-18
carried (a copy of the valid mask, which the losses now read instead).

    .venv/bin/python benchmarks/bench_loader.py --root DSM --repo_id local/uncgrasp_pretrain_mixed \
        --output docs/results/speed/bench_loader.json

Both variants are written from DSM into a temporary folder with LeRobot's own dataset tools
(`remove_feature`, `add_features`: what `lerobot-edit-dataset` runs), then read item by item,
interleaved, `--repeats` times; the figures are CPU milliseconds per item (one torch thread), the
work a loader worker does for every sample of every lerobot-train step.

Then, for each variant, `--loader_steps` steps through the loader as lerobot-train builds it (LeRobot's
EpisodeAwareSampler shuffled, one persistent worker, prefetch 4, LeRobot's `cycle`), each step spending
`--model_step_s` seconds of one-thread compute as the model step would: the wait for each batch, by its
position in the epoch. An epoch of a 300-bin dataset is 25 batches of 12, and the DataLoader starts an
epoch's prefetch only when the last one is consumed, so the first batches of every epoch wait for the worker.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import torch
from lerobot.datasets.dataset_tools import add_features, remove_feature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.sampler import EpisodeAwareSampler
from lerobot.utils.utils import cycle

from lerobot_uncgrasp.constants import OBS_MASK, VIDEO_BACKEND

OLD_TARGET_MASK = "target.mask"


def ms_per_item(dataset: LeRobotDataset, items: int) -> float:
    start = time.process_time()
    for i in range(items):
        dataset[i % len(dataset)]
    return (time.process_time() - start) / items * 1e3


def busy(seconds: float) -> None:
    a = torch.rand(128, 128)
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        a = (a @ a).clamp_(-1, 1)


def waits_by_epoch_position(dataset: LeRobotDataset, steps: int, batch_size: int, model_step_s: float) -> dict:
    """Seconds waited for each batch through lerobot-train's loader, grouped by the batch's place in its epoch."""
    sampler = EpisodeAwareSampler(dataset.meta.episodes["dataset_from_index"], dataset.meta.episodes["dataset_to_index"],
                                  shuffle=True, seed=1000)
    loader = torch.utils.data.DataLoader(dataset, batch_size=batch_size, sampler=sampler, num_workers=1,
                                         prefetch_factor=4, persistent_workers=True)
    per_epoch = len(loader)
    batches = cycle(loader)
    next(batches)  # the worker's start-up is not a step
    waits = []
    for _ in range(steps):
        start = time.perf_counter()
        next(batches)
        waits.append(time.perf_counter() - start)
        busy(model_step_s)
    position = [(i + 1) % per_epoch for i in range(steps)]
    first = [w for w, p in zip(waits, position, strict=True) if p < 5]
    rest = [w for w, p in zip(waits, position, strict=True) if p >= 5]
    return {
        "batches_per_epoch": per_epoch,
        "mean_wait_s": sum(waits) / steps,
        "mean_wait_s_first_5_of_an_epoch": sum(first) / max(len(first), 1),
        "mean_wait_s_rest_of_an_epoch": sum(rest) / max(len(rest), 1),
        "data_share_of_step": sum(waits) / (sum(waits) + steps * model_step_s),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", required=True, help="a pretraining dataset (with or without target.mask)")
    parser.add_argument("--repo_id", default="local/uncgrasp_pretrain")
    parser.add_argument("--items", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--loader_steps", type=int, default=100, help="0: items only")
    parser.add_argument("--model_step_s", type=float, default=0.30, help="compute per step (lerobot-train's updt_s)")
    parser.add_argument("--batch_size", type=int, default=12)
    parser.add_argument("--output", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)

    source = LeRobotDataset(args.repo_id, root=args.root, video_backend=VIDEO_BACKEND)
    with tempfile.TemporaryDirectory() as tmp:
        if OLD_TARGET_MASK in source.features:
            old = source
            new = remove_feature(source, [OLD_TARGET_MASK], output_dir=Path(tmp) / "new", repo_id=args.repo_id + "_new")
        else:
            new = source
            masks = torch.stack([source[i][OBS_MASK][0] for i in range(len(source))]).numpy()
            info = {"dtype": "float32", "shape": masks.shape[1:], "names": ["height", "width"]}
            old = add_features(source, {OLD_TARGET_MASK: (masks, info)}, output_dir=Path(tmp) / "old",
                               repo_id=args.repo_id + "_old")
        cases = {"with target.mask (before)": old, "without (now)": new}
        for dataset in cases.values():
            dataset[0]  # open the files before timing
        times = {name: [] for name in cases}
        for _ in range(args.repeats):
            for name, dataset in cases.items():
                times[name].append(ms_per_item(dataset, args.items))
        loader = {name: waits_by_epoch_position(dataset, args.loader_steps, args.batch_size, args.model_step_s)
                  for name, dataset in cases.items()} if args.loader_steps else {}
    medians = {name: sorted(t)[len(t) // 2] for name, t in times.items()}
    before, now = medians.values()
    result = {
        "root": str(args.root),
        "frames": len(source),
        "items_per_repeat": args.items,
        "cpu_ms_per_item": times,
        "median_cpu_ms_per_item": medians,
        "now_over_before": now / before,
        "model_step_s": args.model_step_s,
        "loader": loader,
    }
    for name, value in medians.items():
        print(f"{name:28s} {value:6.2f} CPU ms per item")
    print(f"now / before: {now / before:.2f}")
    for name, r in loader.items():
        print(f"{name:28s} wait per step {r['mean_wait_s']:.3f} s (first 5 of an epoch {r['mean_wait_s_first_5_of_an_epoch']:.3f}, "
              f"the rest {r['mean_wait_s_rest_of_an_epoch']:.3f}): {100 * r['data_share_of_step']:.0f} % of the step")
    if args.output:
        args.output.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
