"""`uncgrasp-hub`: push or pull checkpoints and episode datasets, or keep a run in sync (`lerobot_uncgrasp.hub`).

    uncgrasp-hub push-checkpoint --checkpoint=outputs/train/run/checkpoints/last --repo_id=user/uncgrasp-policy [--metrics=eval.json]
    uncgrasp-hub push-dataset    --root=~/.cache/huggingface/lerobot/user/grasps --repo_id=user/grasps
    uncgrasp-hub pull-checkpoint --repo_id=user/uncgrasp-policy [--local_dir=DIR] [--revision=REV]
    uncgrasp-hub pull-dataset    --repo_id=user/grasps [--local_dir=DIR]
    uncgrasp-hub sync --datasets='{ROOT: user/grasps}' --checkpoints='{RUN_DIR: user/policy}' --every_min=10
    uncgrasp-hub stage-checkpoint --checkpoint=CKPT --repo_id=user/policy --out_dir=OUT   (the exact Hub layout, no upload)
    uncgrasp-hub cache-shipped   (the checkpoints shipped in pretrained/ as huggingface_hub's cached revision of their
                                  repo ids, where it has none: `lerobot-eval --policy.path=<repo id>` then works offline)

The first word is the `--command=` choice (`uncgrasp-hub --command=pull-checkpoint ...` is the same).
Exits 0 on success; 1 with a one-line message when the Hub cannot be reached in time, a folder is
not a checkpoint or dataset, or a checkpoint file is corrupt; 2 when the flags are wrong.
"""

import json
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser

from lerobot_uncgrasp.cli import run_command

# The flags each command needs.
COMMANDS = {
    "push-checkpoint": ("checkpoint", "repo_id"),
    "push-dataset": ("root", "repo_id"),
    "pull-checkpoint": ("repo_id",),
    "pull-dataset": ("repo_id",),
    "stage-checkpoint": ("checkpoint", "repo_id", "out_dir"),
    "stage-dataset": ("root", "repo_id", "out_dir"),
    "sync": (),
    "cache-shipped": (),
}


@dataclass
class HubConfig:
    command: str = ""  # one of COMMANDS
    checkpoint: Path | None = None  # push-/stage-checkpoint: a checkpoint folder (or a run's checkpoints/last)
    root: Path | None = None  # push-/stage-dataset: a dataset root
    repo_id: str | None = None
    out_dir: Path | None = None  # stage-*: where the Hub layout is written
    metrics: Path | None = None  # push-/stage-checkpoint: a JSON file of evaluation metrics for the model card
    revision: str | None = None  # pull-*
    local_dir: Path | None = None  # pull-*: None: the Hub cache
    # sync: {dataset root: repo id} and {run or checkpoint folder: repo id}, pushed every `every_min` minutes.
    datasets: dict[str, str] = field(default_factory=dict)
    checkpoints: dict[str, str] = field(default_factory=dict)
    every_min: float = 10.0
    retry_s: float = 10.0
    endpoint: str | None = None  # None: HF_ENDPOINT or huggingface.co
    private: bool = False  # create new repos as private

    def __post_init__(self):
        if self.command not in COMMANDS:
            raise ValueError(f"Give the command first (or --command=): one of {', '.join(COMMANDS)}; got {self.command!r}")
        missing = [f"--{name}" for name in COMMANDS[self.command] if getattr(self, name) is None]
        if missing:
            raise ValueError(f"uncgrasp-hub {self.command} needs {' '.join(missing)}")
        if self.command == "sync" and not (self.datasets or self.checkpoints):
            raise ValueError("uncgrasp-hub sync needs --datasets='{ROOT: REPO_ID}' and/or --checkpoints='{RUN_DIR: REPO_ID}'")


def _metrics(path: Path | None) -> dict | None:
    return None if path is None else json.loads(Path(path).read_text())


def run_hub_command(cfg: HubConfig) -> bool:
    """Run one command; False when a sync ended with data it could not push."""
    from huggingface_hub import HfApi

    from lerobot_uncgrasp.hub.sync import HubSync, SyncJob
    from lerobot_uncgrasp.hub.transfer import (
        pull_checkpoint,
        pull_dataset,
        push_checkpoint,
        push_dataset,
        stage_checkpoint,
        stage_dataset,
    )

    api = HfApi(endpoint=cfg.endpoint)
    if cfg.command == "push-checkpoint":
        with tempfile.TemporaryDirectory() as tmp:
            print(push_checkpoint(cfg.checkpoint, cfg.repo_id, Path(tmp) / "stage", _metrics(cfg.metrics), api=api,
                                  private=cfg.private))
    elif cfg.command == "push-dataset":
        with tempfile.TemporaryDirectory() as tmp:
            print(push_dataset(cfg.root, cfg.repo_id, Path(tmp) / "stage", api=api, private=cfg.private))
    elif cfg.command == "pull-checkpoint":
        print(pull_checkpoint(cfg.repo_id, cfg.revision, cfg.local_dir, api=api))
    elif cfg.command == "pull-dataset":
        print(pull_dataset(cfg.repo_id, cfg.revision, cfg.local_dir, api=api))
    elif cfg.command == "stage-checkpoint":
        print(stage_checkpoint(cfg.checkpoint, cfg.out_dir, cfg.repo_id, _metrics(cfg.metrics)))
    elif cfg.command == "stage-dataset":
        print(stage_dataset(cfg.root, cfg.out_dir, cfg.repo_id))
    elif cfg.command == "cache-shipped":
        from lerobot_uncgrasp.hub.shipped import cache_shipped_checkpoints

        print(json.dumps({repo_id: str(folder) for repo_id, folder in cache_shipped_checkpoints().items()}, indent=2))
    elif cfg.command == "sync":
        jobs = [SyncJob("dataset", Path(r), repo, private=cfg.private) for r, repo in cfg.datasets.items()]
        jobs += [SyncJob("checkpoint", Path(c), repo, private=cfg.private) for c, repo in cfg.checkpoints.items()]
        sync = HubSync(jobs, every_s=60 * cfg.every_min, retry_base_s=cfg.retry_s, api=api)
        sync.sync_now()
        sync.start()
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            ok = sync.stop(final_push=True)
            print(json.dumps(sync.status(), indent=2))
            return ok
    return True


@parser.wrap()
def hub(cfg: HubConfig) -> None:
    from lerobot_uncgrasp.hub.limits import HubUnavailable
    from lerobot_uncgrasp.hub.transfer import HubLayoutError
    from lerobot_uncgrasp.hub.verify import CheckpointError

    try:
        ok = run_hub_command(cfg)
    except (HubUnavailable, HubLayoutError, CheckpointError, FileNotFoundError) as e:
        print(f"uncgrasp-hub {cfg.command}: error: {e}", file=sys.stderr)
        raise SystemExit(1) from None
    if not ok:
        raise SystemExit(1)


def main() -> None:
    run_command(hub, bare_flags=("--private",), subcommands=True)


if __name__ == "__main__":
    main()
