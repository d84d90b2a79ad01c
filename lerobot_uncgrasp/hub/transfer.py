"""Push and pull of checkpoints and episode datasets, in exactly the layout the Hub holds.

Hub layouts:
  model repo   = a LeRobot `pretrained_model/` folder (config.json, model.safetensors,
                 train_config.json, policy_{pre,post}processor*.json/.safetensors) + README.md (card)
                 + metrics.json when metrics were given
  dataset repo = a LeRobotDataset v3 root (meta/, data/, videos/ or images/) + README.md (card),
                 tagged with the dataset's codebase version (LeRobot loads that tag)

`stage_*` builds that layout in a local folder (what is uploaded, byte for byte); `push_*` stages
and uploads it; `pull_*` accepts a repo id or a local folder in the same layout.
"""

from __future__ import annotations

import json
import logging
import shutil
import threading
from dataclasses import replace
from pathlib import Path

from lerobot_uncgrasp.hub.cards import render_dataset_card, render_model_card
from lerobot_uncgrasp.hub.limits import HubLimits, HubUnavailable, bounded_hub_call, endpoint_of, hub_limits
from lerobot_uncgrasp.hub.verify import CHECKPOINT_REQUIRED, check_local_path, verify_pretrained_model

logger = logging.getLogger(__name__)

CHECKPOINT_PATTERNS = ("*.json", "*.safetensors", "*.md", "*.yaml")
TRAIN_CONFIG = "train_config.json"  # lerobot-train's config beside the weights
ONLINE_CONFIG = "online_config.json"  # uncgrasp-online's
DATASET_REQUIRED = ("meta/info.json",)
SHIPPED_RETRIES = 1  # at most this many retries before a shipped repo id falls back to its shipped copy


class HubLayoutError(ValueError):
    """A folder is not a checkpoint or dataset in the layout the Hub expects."""


def find_pretrained_model(path: str | Path) -> Path:
    """The `pretrained_model` folder of a LeRobot training output: accepts the folder itself, a
    `checkpoints/<step>` folder, a run folder (takes `checkpoints/last`) or a pulled Hub snapshot."""
    p = Path(path)
    for candidate in (p, p / "pretrained_model", p / "checkpoints" / "last" / "pretrained_model"):
        if all((candidate / f).is_file() for f in CHECKPOINT_REQUIRED):
            return candidate
    raise HubLayoutError(f"No checkpoint at {p}: expected {CHECKPOINT_REQUIRED} in it or in pretrained_model/ below it")


def check_dataset_root(root: str | Path) -> Path:
    root = Path(root)
    missing = [f for f in DATASET_REQUIRED if not (root / f).is_file()]
    if missing or not (root / "data").is_dir():
        raise HubLayoutError(f"No LeRobotDataset at {root}: missing {missing or ['data/']}")
    return root


def stage_checkpoint(checkpoint: str | Path, out_dir: str | Path, repo_id: str, metrics: dict | None = None) -> Path:
    """Write the model repo's exact content into `out_dir` (replaced) and return it. The checkpoint is
    verified first (every JSON parses, every safetensors file loads, all weights finite): a
    truncated or corrupt model is never staged for publishing (`CheckpointError` names the file)."""
    src = verify_pretrained_model(find_pretrained_model(checkpoint))
    out = Path(out_dir)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    for pattern in CHECKPOINT_PATTERNS:
        for f in src.glob(pattern):
            if f.is_file() and f.name != "README.md":
                shutil.copy2(f, out / f.name)
    for run_config in (TRAIN_CONFIG, ONLINE_CONFIG):
        if (out / run_config).is_file():
            (out / run_config).write_text(json.dumps(portable_run_config(_read_json(out / run_config)), indent=4))
    policy_config = _read_json(out / "config.json")
    portable = portable_policy_config(policy_config)
    if portable != policy_config:
        (out / "config.json").write_text(json.dumps(portable, indent=4))
    if metrics:
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=str))
    # A lerobot-train / uncgrasp-online checkpoint keeps its step (and the online run's state) beside pretrained_model/.
    state_dir = src.parent / "training_state"
    step = _read_json(state_dir / "training_step.json").get("step")
    online = {k: v for k, v in _read_json(state_dir / "online_state.json").items() if isinstance(v, int | float | str | bool)}
    card_metrics = {**({"online_run": online} if online else {}), **(metrics or {})}
    (out / "README.md").write_text(render_model_card(out, repo_id, card_metrics, step=step))
    return out


def portable_run_config(config: dict) -> dict:
    """A run's `train_config.json` (lerobot-train) or `online_config.json` (uncgrasp-online) as it may be
    published: the publisher's local folders (the dataset's `root`, the online run's `offline_dataset_root`,
    the run's `output_dir`) become null, so that a dataset resolves by its repo id, and a local base model
    becomes its Hub repo id when it is a shipped checkpoint, else null. A Hub repo id stays."""
    out = dict(config)
    if isinstance(out.get("dataset"), dict) and out["dataset"].get("root") is not None:
        out["dataset"] = {**out["dataset"], "root": None}
    for key in ("output_dir", "offline_dataset_root"):
        if out.get(key) is not None:
            out[key] = None
    if isinstance(out.get("policy"), dict):
        out["policy"] = portable_policy_config(out["policy"])
    return out


def portable_policy_config(policy: dict) -> dict:
    """A policy config (config.json, or a run config's `policy`) whose `pretrained_path` names no local folder."""
    if not _is_local_path(policy.get("pretrained_path")):
        return policy
    return {**policy, "pretrained_path": portable_pretrained_path(policy["pretrained_path"])}


def portable_pretrained_path(path: str) -> str | None:
    """A local base model as a published config may name it: the Hub repo id of a shipped checkpoint's
    folder, else None (a folder of the publisher's machine means nothing elsewhere)."""
    from lerobot_uncgrasp.hub.shipped import SHIPPED_CHECKPOINTS, shipped_dir

    resolved = Path(path).resolve()
    for repo_id, folder in SHIPPED_CHECKPOINTS.items():
        if resolved == (shipped_dir() / folder).resolve():
            return repo_id
    return None


def _is_local_path(value) -> bool:
    """A `pretrained_path` that names a folder of this machine (absolute, or there), not a Hub repo id."""
    return isinstance(value, str) and (Path(value).is_absolute() or Path(value).exists())


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except json.JSONDecodeError:
        return {}


def stage_dataset(root: str | Path, out_dir: str | Path, repo_id: str, lock: threading.Lock | None = None) -> Path:
    """Copy a dataset root into `out_dir` (replaced) with its card. `lock`, when given, is held
    while copying, so a writer holding it between bins never has a half-written bin uploaded."""
    src = check_dataset_root(root)
    out = Path(out_dir)
    if out.exists():
        shutil.rmtree(out)
    ignore = shutil.ignore_patterns("*.tmp", "*.lock", ".cache", "journal*", "*.npz", "*.bak")
    if lock is not None:
        with lock:
            shutil.copytree(src, out, ignore=ignore)
    else:
        shutil.copytree(src, out, ignore=ignore)
    (out / "README.md").write_text(render_dataset_card(out, repo_id))
    return out


def _api(api=None, endpoint: str | None = None, token: str | None = None):
    if api is not None:
        return api
    from huggingface_hub import HfApi

    return HfApi(endpoint=endpoint, token=token)


def upload_staged(
    staged: Path, repo_id: str, repo_type: str, api=None, private: bool = False, message: str | None = None, tag: str | None = None
) -> str:
    """Create the repo if needed and upload a staged folder in one commit; returns the commit URL.
    Bounded in time (`hub.limits`): `HubUnavailable` names the endpoint when the Hub does not answer."""
    api = _api(api)

    def upload() -> str:
        api.create_repo(repo_id=repo_id, repo_type=repo_type, private=private, exist_ok=True)
        info = api.upload_folder(
            repo_id=repo_id,
            repo_type=repo_type,
            folder_path=str(staged),
            commit_message=message or f"uncgrasp: upload {repo_type} from {staged.name}",
        )
        if tag is not None:
            api.create_tag(repo_id=repo_id, repo_type=repo_type, tag=tag, exist_ok=True)
        return getattr(info, "commit_url", str(info))

    return bounded_hub_call(upload, f"push of {repo_type} {repo_id}", endpoint_of(api))


def push_checkpoint(
    checkpoint: str | Path, repo_id: str, staging_dir: str | Path, metrics: dict | None = None, api=None, private: bool = False
) -> str:
    staged = stage_checkpoint(checkpoint, staging_dir, repo_id, metrics)
    return upload_staged(staged, repo_id, "model", api=api, private=private, message="uncgrasp: policy, processors, card")


def push_dataset(
    root: str | Path, repo_id: str, staging_dir: str | Path, api=None, private: bool = False, lock: threading.Lock | None = None
) -> str:
    staged = stage_dataset(root, staging_dir, repo_id, lock=lock)
    version = json.loads((staged / "meta" / "info.json").read_text()).get("codebase_version", "v3.0")
    return upload_staged(staged, repo_id, "dataset", api=api, private=private, message="uncgrasp: grasp episodes", tag=version)


def pull_checkpoint(
    repo_id_or_path: str | Path,
    revision: str | None = None,
    local_dir: str | Path | None = None,
    api=None,
    cache_dir: str | Path | None = None,
    local_files_only: bool = False,
    force_download: bool = False,
) -> Path:
    """A local checkpoint folder in Hub layout (`UncGraspPolicy.from_pretrained` takes it). A name that
    can only be a path and does not exist is reported as a missing folder, not tried on the Hub. A repo
    id the project ships (`hub.shipped.SHIPPED_CHECKPOINTS`) that the Hub cannot serve (offline,
    unreachable, out of time, no such repo) gives its shipped folder, and a log line says so."""
    from huggingface_hub.errors import LocalEntryNotFoundError, RepositoryNotFoundError

    from lerobot_uncgrasp.hub.shipped import is_shipped, is_shipped_snapshot, say_shipped, use_shipped_checkpoint

    p = Path(repo_id_or_path)
    if p.exists():
        return find_pretrained_model(p)
    check_local_path(repo_id_or_path, "checkpoint")
    repo_id = str(repo_id_or_path)
    limits = None
    if is_shipped(repo_id):  # a load with a copy at hand: one retry, not the push's patience
        limits = replace(hub_limits(), retries=min(hub_limits().retries, SHIPPED_RETRIES))
    try:
        path = _download(_api(api), repo_id, "model", revision, local_dir, limits=limits, cache_dir=cache_dir,
                         local_files_only=local_files_only, force_download=force_download)
    except (HubUnavailable, RepositoryNotFoundError, LocalEntryNotFoundError) as e:
        if not is_shipped(repo_id):
            raise
        if isinstance(e, RepositoryNotFoundError):
            e.add_note(f"the Hub at {endpoint_of(_api(api))} has no model repo {repo_id}")
        elif isinstance(e, LocalEntryNotFoundError):
            e.add_note(f"{repo_id} is not in huggingface_hub's cache, and local_files_only is set")
        return find_pretrained_model(use_shipped_checkpoint(repo_id, e))
    if is_shipped_snapshot(path):
        say_shipped(repo_id, Path(path), "the Hub did not serve it, huggingface_hub's cached revision is the shipped copy "
                    "(uncgrasp-hub cache-shipped)")
    return find_pretrained_model(path)


def resolve_pretrained(name_or_path: str | Path, revision: str | None = None, **download_kwargs) -> Path:
    """The local folder behind a policy name: a local folder as it is, a Hub repo id downloaded (or
    its shipped copy, see `pull_checkpoint`). What the policy's and the processors' loaders use."""
    if Path(str(name_or_path)).is_dir():
        return Path(str(name_or_path))
    return pull_checkpoint(name_or_path, revision=revision, **download_kwargs)


def _download(api, repo_id: str, repo_type: str, revision: str | None, local_dir, limits: HubLimits | None = None,
              **kwargs) -> str:
    def download() -> str:
        return api.snapshot_download(repo_id=repo_id, repo_type=repo_type, revision=revision, local_dir=local_dir,
                                     **kwargs)

    return bounded_hub_call(download, f"pull of {repo_type} {repo_id} (not a local folder either)", endpoint_of(api),
                            limits=limits)


def pull_dataset(repo_id_or_path: str | Path, revision: str | None = None, local_dir: str | Path | None = None, api=None) -> Path:
    """A local LeRobotDataset root (`LeRobotDataset(repo_id, root=...)` takes it)."""
    p = Path(repo_id_or_path)
    if p.exists():
        return check_dataset_root(p)
    check_local_path(repo_id_or_path, "dataset")
    return check_dataset_root(_download(_api(api), str(repo_id_or_path), "dataset", revision, local_dir))
