"""`uncgrasp-hub`: push or pull checkpoints and episode datasets, or keep a run in sync.

    uncgrasp-hub push-checkpoint outputs/train/run/checkpoints/last  user/uncgrasp-policy [--metrics eval.json]
    uncgrasp-hub push-dataset    ~/.cache/huggingface/lerobot/user/grasps  user/grasps
    uncgrasp-hub pull-checkpoint user/uncgrasp-policy [--local-dir DIR] [--revision REV]
    uncgrasp-hub pull-dataset    user/grasps [--local-dir DIR]
    uncgrasp-hub sync --dataset ROOT user/grasps --checkpoint RUN_DIR user/policy --every-min 10
    uncgrasp-hub stage-checkpoint CKPT user/policy OUT_DIR   (write the exact Hub layout locally, no upload)
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
from pathlib import Path

from lerobot_uncgrasp.hub.limits import HubUnavailable
from lerobot_uncgrasp.hub.sync import HubSync, SyncJob
from lerobot_uncgrasp.hub.transfer import (
    HubLayoutError,
    pull_checkpoint,
    pull_dataset,
    push_checkpoint,
    push_dataset,
    stage_checkpoint,
    stage_dataset,
)
from lerobot_uncgrasp.hub.verify import CheckpointError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uncgrasp-hub", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--endpoint", default=None, help="Hub endpoint (default: HF_ENDPOINT or huggingface.co)")
    p.add_argument("--private", action="store_true", help="create new repos as private")
    sub = p.add_subparsers(dest="command", required=True)
    pc = sub.add_parser("push-checkpoint", help="upload a policy checkpoint with its model card")
    pc.add_argument("checkpoint", type=Path)
    pc.add_argument("repo_id")
    pc.add_argument("--metrics", type=Path, default=None, help="JSON file of evaluation metrics for the card")
    pd = sub.add_parser("push-dataset", help="upload a grasp-episode LeRobotDataset with its dataset card")
    pd.add_argument("root", type=Path)
    pd.add_argument("repo_id")
    for name in ("pull-checkpoint", "pull-dataset"):
        q = sub.add_parser(name)
        q.add_argument("repo_id")
        q.add_argument("--revision", default=None)
        q.add_argument("--local-dir", type=Path, default=None)
    sc = sub.add_parser("stage-checkpoint", help="write the checkpoint's exact Hub layout into a folder")
    sc.add_argument("checkpoint", type=Path)
    sc.add_argument("repo_id")
    sc.add_argument("out_dir", type=Path)
    sc.add_argument("--metrics", type=Path, default=None)
    sd = sub.add_parser("stage-dataset", help="write the dataset's exact Hub layout into a folder")
    sd.add_argument("root", type=Path)
    sd.add_argument("repo_id")
    sd.add_argument("out_dir", type=Path)
    sy = sub.add_parser("sync", help="push datasets and checkpoints every M minutes until interrupted")
    sy.add_argument("--dataset", nargs=2, action="append", default=[], metavar=("ROOT", "REPO_ID"))
    sy.add_argument("--checkpoint", nargs=2, action="append", default=[], metavar=("RUN_OR_CKPT", "REPO_ID"))
    sy.add_argument("--every-min", type=float, default=10.0)
    sy.add_argument("--retry-s", type=float, default=10.0)
    return p


def _metrics(path: Path | None) -> dict | None:
    return None if path is None else json.loads(Path(path).read_text())


def main(argv: list[str] | None = None) -> int:
    """0 on success; 1 with a one-line message (no traceback) when the Hub cannot be reached in time,
    a folder is not a checkpoint or dataset, or a checkpoint file is corrupt."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    args = _parser().parse_args(argv)
    try:
        return _run(args)
    except (HubUnavailable, HubLayoutError, CheckpointError, FileNotFoundError) as e:
        print(f"uncgrasp-hub {args.command}: error: {e}", file=sys.stderr)
        return 1


def _run(args) -> int:
    from huggingface_hub import HfApi

    api = HfApi(endpoint=args.endpoint)
    if args.command == "push-checkpoint":
        with tempfile.TemporaryDirectory() as tmp:
            print(push_checkpoint(args.checkpoint, args.repo_id, Path(tmp) / "stage", _metrics(args.metrics), api=api, private=args.private))
    elif args.command == "push-dataset":
        with tempfile.TemporaryDirectory() as tmp:
            print(push_dataset(args.root, args.repo_id, Path(tmp) / "stage", api=api, private=args.private))
    elif args.command == "pull-checkpoint":
        print(pull_checkpoint(args.repo_id, args.revision, args.local_dir, api=api))
    elif args.command == "pull-dataset":
        print(pull_dataset(args.repo_id, args.revision, args.local_dir, api=api))
    elif args.command == "stage-checkpoint":
        print(stage_checkpoint(args.checkpoint, args.out_dir, args.repo_id, _metrics(args.metrics)))
    elif args.command == "stage-dataset":
        print(stage_dataset(args.root, args.out_dir, args.repo_id))
    elif args.command == "sync":
        jobs = [SyncJob("dataset", Path(r), repo, private=args.private) for r, repo in args.dataset]
        jobs += [SyncJob("checkpoint", Path(c), repo, private=args.private) for c, repo in args.checkpoint]
        if not jobs:
            raise SystemExit("sync needs at least one --dataset or --checkpoint")
        sync = HubSync(jobs, every_s=60 * args.every_min, retry_base_s=args.retry_s, api=api)
        sync.sync_now()
        sync.start()
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            ok = sync.stop(final_push=True)
            print(json.dumps(sync.status(), indent=2))
            return 0 if ok else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
