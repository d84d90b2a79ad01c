"""The loader's cost per pretraining frame: LeRobotDataset.__getitem__ on the dataset as uncgrasp now
writes it, against the same frames with the "target.mask" plane that datasets made before 2026-12-18
carried (a copy of the valid mask, which the losses now read instead).

    .venv/bin/python benchmarks/bench_loader.py --root DSM --repo_id local/uncgrasp_pretrain_mixed \
        --output docs/results/speed/bench_loader.json

Both variants are written from DSM into a temporary folder with LeRobot's own dataset tools
(`remove_feature`, `add_features`: what `lerobot-edit-dataset` runs), then read item by item,
interleaved, `--repeats` times; the figures are CPU milliseconds per item (one torch thread), the
work a loader worker does for every sample of every lerobot-train step.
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

from lerobot_uncgrasp.constants import OBS_MASK, VIDEO_BACKEND

OLD_TARGET_MASK = "target.mask"


def ms_per_item(dataset: LeRobotDataset, items: int) -> float:
    start = time.process_time()
    for i in range(items):
        dataset[i % len(dataset)]
    return (time.process_time() - start) / items * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", required=True, help="a pretraining dataset (with or without target.mask)")
    parser.add_argument("--repo_id", default="local/uncgrasp_pretrain")
    parser.add_argument("--items", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=5)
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
    medians = {name: sorted(t)[len(t) // 2] for name, t in times.items()}
    before, now = medians.values()
    result = {
        "root": str(args.root),
        "frames": len(source),
        "items_per_repeat": args.items,
        "cpu_ms_per_item": times,
        "median_cpu_ms_per_item": medians,
        "now_over_before": now / before,
    }
    for name, value in medians.items():
        print(f"{name:28s} {value:6.2f} CPU ms per item")
    print(f"now / before: {now / before:.2f}")
    if args.output:
        args.output.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
