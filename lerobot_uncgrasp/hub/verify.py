"""Checks of a checkpoint folder before it is loaded or uploaded: every error names the file.

A checkpoint with a valid safetensors header but NaN weights loads without complaint in torch and
then drives the robot with NaN scores; a truncated file gives a safetensors error that names no
file; a broken config.json a JSON error without a path. These checks run at load
(`UncGraspPolicy.from_pretrained`) and before any Hub upload (`stage_checkpoint`).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

CHECKPOINT_REQUIRED = ("config.json", "model.safetensors")  # the files that make a folder a checkpoint


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or holds corrupt values; the message names the file."""


class MissingLocalPath(FileNotFoundError, ValueError):
    """A path meant as a local folder does not exist (a ValueError too: a refused input for the CLIs)."""


# A Hub repo id is "name" or "owner/name" (letters, digits, "-", "_", "."); anything else is a path.
_REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*(/[A-Za-z0-9][A-Za-z0-9._-]*)?$")


def looks_like_local_path(name: str | Path) -> bool:
    """True when `name` cannot be a Hub repo id, so it must be meant as a local folder. A `Path` is
    judged by its text too: LeRobot hands a Hub repo id on as `Path(repo_id)` (`config.pretrained_path`)."""
    s = str(name)
    return (
        s.startswith((".", "/", "~")) or "\\" in s or s.count("/") > 1
        or not _REPO_ID.match(s) or s.endswith("pretrained_model")
    )


def check_local_path(name: str | Path, what: str = "--policy.path") -> None:
    """Raise FileNotFoundError when `name` is meant as a local folder and does not exist, instead
    of letting the Hub client call it an invalid repo id or a connection problem."""
    p = Path(str(name)).expanduser()
    if not p.exists() and looks_like_local_path(name):
        parent = next((a for a in p.absolute().parents if a.exists()), None)
        raise MissingLocalPath(
            f"{what}={name}: no such folder (it is not a Hub repo id either); the nearest existing folder is {parent}"
        )


def read_json_file(path: str | Path) -> dict:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError as e:
        raise CheckpointError(f"{path}: missing") from e
    except (OSError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{path}: unreadable ({e})") from e
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno}); the file is corrupt") from e
    if not isinstance(value, dict):
        raise CheckpointError(f"{path}: expected a JSON object, got {type(value).__name__}")
    return value


def load_safetensors_file(path: str | Path) -> dict:
    """The tensors of a safetensors file (on CPU), every floating tensor checked to be finite."""
    import torch
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        tensors = load_file(str(path), device="cpu")
    except Exception as e:  # SafetensorError, OSError: truncated, overwritten header, wrong format
        raise CheckpointError(f"{path}: not a readable safetensors file ({e}); it is truncated or corrupt") from e
    for name, t in tensors.items():
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            bad = int((~torch.isfinite(t)).sum())
            raise CheckpointError(f"{path}: tensor {name!r} holds {bad} NaN or inf values of {t.numel()}; the weights are corrupt")
    return tensors


def verify_pretrained_model(folder: str | Path) -> Path:
    """Check every JSON and safetensors file of a `pretrained_model` folder; returns the folder."""
    folder = Path(folder)
    read_json_file(folder / "config.json")
    load_safetensors_file(folder / "model.safetensors")
    for f in sorted(folder.glob("*.json")):
        read_json_file(f)
    for f in sorted(folder.glob("*.safetensors")):
        if f.name != "model.safetensors":
            load_safetensors_file(f)
    return folder
