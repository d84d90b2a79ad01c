"""The checkpoints the project ships in the repository, standing in for their Hub repos when the Hub cannot be reached.

`SHIPPED_CHECKPOINTS` is the one table: a Hub repo id -> its folder under `pretrained/` (a LeRobot
`pretrained_model` folder with its model card). Resolving a policy name (`UncGraspPolicy.from_pretrained`,
the processors, `--policy.path` of the uncgrasp commands, `uncgrasp-hub pull-checkpoint`) asks the Hub
first (`transfer.pull_checkpoint`, bounded by `hub.limits`); when the Hub cannot be reached (HF_HUB_OFFLINE=1,
refused connection, timeout) or has no such repo and the repo id is in the table, the shipped folder is used
and one log line says so. `lerobot-eval` and the other LeRobot commands read `config.json` through
huggingface_hub before any uncgrasp code runs; `cache_shipped_checkpoints()` (`uncgrasp-hub cache-shipped`)
places the shipped folders in huggingface_hub's cache as those repos' cached revision, which huggingface_hub
itself then serves offline; a Hub that is reachable and holds the repo still wins.

`pretrained/` is found as `data_dir("pretrained")`: the source tree, a wheel's `share/uncgrasp/pretrained`,
or `UNCGRASP_PRETRAINED_DIR`.
"""

from __future__ import annotations

import hashlib
import logging
import shutil
from pathlib import Path

from lerobot_uncgrasp.hub.verify import CHECKPOINT_REQUIRED
from lerobot_uncgrasp.resources import data_dir

logger = logging.getLogger(__name__)

# Hub repo id -> folder under pretrained/. Registering a checkpoint: copy its pretrained_model folder
# (with README.md from hub_cards/) to pretrained/<folder>/ and give it a line here.
SHIPPED_OFFLINE_MV = "uncgrasp/offline-mv-n3-48x64"  # offline MV ConvSAC, N = 3, 48x64 maps (the demo's start)
# The same policy after 3000 online steps per agent of epistemic-adaptive UCB (docs/results/online_curve).
SHIPPED_ONLINE_MV = "uncgrasp/epistemic-adaptive-mv-n3-48x64"
SHIPPED_OFFLINE_QR = "uncgrasp/offline-qr10-n3-48x64"  # offline QR ConvSAC, 10 quantiles, N = 3, 48x64 maps
# Offline MV ConvSAC, N = 3, at the paper's 96x128 grid with the default trunk of 26 cells (docs/results/trunk).
SHIPPED_OFFLINE_MV_96 = "uncgrasp/offline-mv-n3-96x128"
# The same at 96x128 with a 1-block trunk (receptive field 18 cells), pretrained on mixed bins (regular and hard
# kinds) instead of regular ones only (docs/results/mixed96).
SHIPPED_OFFLINE_MV_96_MIXED = "uncgrasp/offline-mv-n3-96x128-mixed"
# The same recipe trained longer: 12000 steps at the constant lr, then 2000 with the lr annealed from 3e-4 to 0
# (docs/results/offline_data section 7, docs/results/offline_data/train_long.sh). Its config.json carries the recipe's
# constant lr 1e-3 for training continued from it (online, as the protocol runs it); train_config.json records the anneal.
SHIPPED_OFFLINE_MV_96_14K = "uncgrasp/offline-mv-n3-96x128-mixed-14k"
# Its online counterpart: 3000 online steps per agent of epistemic-adaptive UCB from it, half of the learner steps on
# its pretraining frames (docs/results/online_frames, run s0).
SHIPPED_ONLINE_MV_96 = "uncgrasp/epistemic-adaptive-mv-n3-96x128"
# 3000 online steps per agent from the 14k policy in the same regime (docs/results/offline_data section 8, run s0).
SHIPPED_ONLINE_MV_96_14K = "uncgrasp/epistemic-adaptive-mv-n3-96x128-14k"
# The same at the paper's online lr 1e-4 (configs/online_*.json since session 31; docs/results/online_lr, run lr4_s10,
# the median of its three seeds).
SHIPPED_ONLINE_MV_96_14K_LR4 = "uncgrasp/epistemic-adaptive-mv-n3-96x128-14k-lr1e-4"
# The QR-10 twin of the mixed MV checkpoint: the same command with configs/offline_qr.json (docs/results/online_protocol).
SHIPPED_OFFLINE_QR_96_MIXED = "uncgrasp/offline-qr10-n3-96x128-mixed"
# Its online counterpart: 3000 online steps of epistemic-adaptive UCB from it, in the MV runs' regime
# (docs/results/online_protocol, run qr_epi_s0).
SHIPPED_ONLINE_QR_96 = "uncgrasp/epistemic-adaptive-qr10-n3-96x128"
# The same at the paper's online lr 1e-4 (docs/results/paper_scale, run qr4_s8).
SHIPPED_ONLINE_QR_96_LR4 = "uncgrasp/epistemic-adaptive-qr10-n3-96x128-lr1e-4"
SHIPPED_CHECKPOINTS: dict[str, str] = {
    SHIPPED_OFFLINE_MV: "offline-mv-n3-48x64",
    SHIPPED_ONLINE_MV: "epistemic-adaptive-mv-n3-48x64",
    SHIPPED_OFFLINE_QR: "offline-qr10-n3-48x64",
    SHIPPED_OFFLINE_MV_96: "offline-mv-n3-96x128",
    SHIPPED_OFFLINE_MV_96_MIXED: "offline-mv-n3-96x128-mixed",
    SHIPPED_OFFLINE_MV_96_14K: "offline-mv-n3-96x128-mixed-14k",
    SHIPPED_ONLINE_MV_96: "epistemic-adaptive-mv-n3-96x128",
    SHIPPED_ONLINE_MV_96_14K: "epistemic-adaptive-mv-n3-96x128-14k",
    SHIPPED_ONLINE_MV_96_14K_LR4: "epistemic-adaptive-mv-n3-96x128-14k-lr1e-4",
    SHIPPED_OFFLINE_QR_96_MIXED: "offline-qr10-n3-96x128-mixed",
    SHIPPED_ONLINE_QR_96: "epistemic-adaptive-qr10-n3-96x128",
    SHIPPED_ONLINE_QR_96_LR4: "epistemic-adaptive-qr10-n3-96x128-lr1e-4",
}

# A snapshot placed in huggingface_hub's cache by `cache_shipped_checkpoints` holds this file, so that a
# load can tell the shipped copy from a real download (and say which it used).
SHIPPED_MARKER = ".uncgrasp-shipped"


class ShippedCheckpointMissing(FileNotFoundError):
    """A repo id of the table whose folder is not (or not completely) in this installation."""


def shipped_dir() -> Path:
    return data_dir("pretrained")


def is_shipped(repo_id: str) -> bool:
    return str(repo_id) in SHIPPED_CHECKPOINTS


def shipped_checkpoint(repo_id: str) -> Path:
    """The shipped folder of `repo_id` (a checkpoint: config.json and model.safetensors in it)."""
    if not is_shipped(repo_id):
        raise KeyError(f"{repo_id} is not a checkpoint the project ships; shipped: {sorted(SHIPPED_CHECKPOINTS)}")
    folder = shipped_dir() / SHIPPED_CHECKPOINTS[str(repo_id)]
    missing = [f for f in CHECKPOINT_REQUIRED if not (folder / f).is_file()]
    if missing:
        raise ShippedCheckpointMissing(f"the shipped copy of {repo_id} is missing: no {', '.join(missing)} in {folder}")
    return folder


def use_shipped_checkpoint(repo_id: str, reason: BaseException | str) -> Path:
    """The shipped folder of `repo_id` in place of its Hub repo (the Hub failed with `reason`), with
    the one log line that says so; `ShippedCheckpointMissing` naming both when the copy is absent."""
    try:
        folder = shipped_checkpoint(repo_id)
    except ShippedCheckpointMissing as missing:
        raise ShippedCheckpointMissing(f"{repo_id}: the Hub cannot serve it ({_one_line(reason)}), and {missing}") from (
            reason if isinstance(reason, BaseException) else None)
    say_shipped(repo_id, folder, f"the Hub cannot serve it ({_one_line(reason)})")
    return folder


_said: set[tuple[str, str]] = set()


def say_shipped(repo_id: str, folder: Path, why: str) -> None:
    """The one log line of a fallback (once per repo id and folder in a process: a command resolves
    its --policy.path for the config, the weights and the processors)."""
    if (repo_id, str(folder)) in _said:
        return
    _said.add((repo_id, str(folder)))
    logger.warning("%s: %s; using the copy shipped with uncgrasp at %s", repo_id, why, folder)


def _one_line(reason: BaseException | str) -> str:
    """A note added to the error (what went wrong, in words) or the error's first line."""
    notes = getattr(reason, "__notes__", None)
    text = notes[-1:] if notes else str(reason).strip().splitlines()
    return text[0] if text else type(reason).__name__


def is_shipped_snapshot(folder: str | Path) -> bool:
    """Whether `folder` is a shipped copy placed in huggingface_hub's cache by `cache_shipped_checkpoints`."""
    return (Path(folder) / SHIPPED_MARKER).is_file()


def _content_hash(folder: Path) -> str:
    """A 40-hex id of the folder's files (names and bytes): the cached revision's name."""
    h = hashlib.sha1()
    for f in sorted(p for p in folder.iterdir() if p.is_file()):
        h.update(f.name.encode() + b"\0")
        with f.open("rb") as stream:
            for chunk in iter(lambda: stream.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


def cache_shipped_checkpoints(cache_dir: str | Path | None = None) -> dict[str, Path]:
    """Put each shipped checkpoint into huggingface_hub's cache as the `main` revision of its repo id,
    where the cache has no `main` revision of it yet or an older shipped one (a revision downloaded
    from the Hub is never replaced). Returns
    {repo id: cached snapshot folder} for the repos whose cached revision is the shipped copy.

    Offline, huggingface_hub serves a repo's cached `main` revision, so every LeRobot command
    (`lerobot-eval --policy.path=<repo id>`, `lerobot-train --policy.path=...`) loads the shipped
    copy without a Hub; online, the Hub's own revision replaces it at the first download."""
    from huggingface_hub import constants

    cache = Path(cache_dir or constants.HF_HUB_CACHE)
    cached = {}
    for repo_id in SHIPPED_CHECKPOINTS:
        try:
            src = shipped_checkpoint(repo_id)
        except ShippedCheckpointMissing as e:
            logger.info("not cached: %s", e)
            continue
        repo_dir = cache / ("models--" + repo_id.replace("/", "--"))
        ref = repo_dir / "refs" / "main"
        revision = _content_hash(src)
        snapshot = repo_dir / "snapshots" / revision
        if ref.is_file():
            current = repo_dir / "snapshots" / ref.read_text().strip()
            if not is_shipped_snapshot(current):
                continue  # a revision downloaded from the Hub: leave huggingface_hub's choice alone
            if current == snapshot:
                cached[repo_id] = current
                continue
            # An older shipped copy (the checkpoint in pretrained/ changed since): replaced below.
        staging = repo_dir / f".shipped-{revision}.partial"
        if staging.exists():
            shutil.rmtree(staging)
        staging.mkdir(parents=True)
        for f in src.iterdir():
            if f.is_file():
                shutil.copyfile(f, staging / f.name)  # bytes only: the shipped files' read-only modes stay behind
        (staging / SHIPPED_MARKER).write_text(f"{repo_id}: the copy shipped with uncgrasp at {src}\n")
        if snapshot.exists():
            shutil.rmtree(snapshot)
        snapshot.parent.mkdir(exist_ok=True)
        staging.rename(snapshot)  # a killed run leaves a .partial folder, never a half snapshot
        ref.parent.mkdir(parents=True, exist_ok=True)
        previous = repo_dir / "snapshots" / ref.read_text().strip() if ref.is_file() else None
        ref.write_text(revision)
        if previous is not None and previous != snapshot and is_shipped_snapshot(previous):
            shutil.rmtree(previous)
        cached[repo_id] = snapshot
        logger.info("%s: the shipped copy %s is huggingface_hub's cached revision %s", repo_id, src, revision)
    return cached
