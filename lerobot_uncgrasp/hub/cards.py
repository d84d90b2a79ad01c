"""Model and dataset cards rendered from `hub_cards/*.md` ($placeholders, `string.Template`)."""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from pathlib import Path
from string import Template

from lerobot_uncgrasp.resources import data_dir

CARDS_DIR = data_dir("hub_cards")
MODEL_CARD = CARDS_DIR / "model_card.md"
DATASET_CARD = CARDS_DIR / "dataset_card.md"

# Policy config fields that describe the uncertainty and exploration settings, when present.
UNCERTAINTY_KEYS = (
    "critic", "ensemble_size", "num_quantiles", "exploration", "uncertainty", "ucb_ratio", "ucb_scale", "ucb_schedule",
    "ucb_schedule_steps", "temperature_init", "learn_temperature", "bootstrap", "bootstrap_prob",
    # how a greedy decision avoids a failed spot, when it stops and where it centres: the card's metrics depend on them
    "retry_exclusion_radius", "retry_area_radius", "retry_area_failures", "min_grasp_q", "pick_centring_radius",
    "min_explore_score",
    # other spellings, for checkpoints of other versions
    "num_agents", "critic_type", "uncertainty_kind", "strategy", "ucb_delta", "delta", "delta_schedule",
)


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict | list):
        return f"`{json.dumps(v)}`"
    return f"`{v}`" if isinstance(v, str) else str(v)


def uncertainty_settings(policy_config: dict) -> dict:
    """The uncertainty/exploration fields of a policy config (top level, or under a nested dict)."""
    found = {}
    for key, value in policy_config.items():
        if key in UNCERTAINTY_KEYS:
            found[key] = value
        elif isinstance(value, dict) and any(word in key for word in ("uncert", "explor", "ucb", "ensemble", "critic")):
            for sub, v in value.items():
                found[f"{key}.{sub}"] = v
    return found


def metrics_table(metrics: dict) -> str:
    if not metrics:
        return "No evaluation metrics were given with this checkpoint."
    rows = ["| metric | value |", "|---|---|"]
    for key, value in sorted(_flatten(metrics).items()):
        rows.append(f"| {key} | {_fmt(value)} |")
    return "\n".join(rows)


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, f"{name}."))
        elif isinstance(v, int | float | str | bool) or v is None:
            out[name] = v
    return out


def render_model_card(
    checkpoint_dir: Path, repo_id: str, metrics: dict | None = None, template: Path = MODEL_CARD, license: str = "apache-2.0",
    step: int | None = None,
) -> str:
    """Model card for a checkpoint folder in Hub layout (config.json, and train_config.json from
    lerobot-train or online_config.json from uncgrasp-online)."""
    checkpoint_dir = Path(checkpoint_dir)
    policy = _read_json(checkpoint_dir / "config.json")
    train = _read_json(checkpoint_dir / "train_config.json") or _read_json(checkpoint_dir / "online_config.json")
    dataset = (train.get("dataset") or {}).get("repo_id") if isinstance(train.get("dataset"), dict) else None
    unc = uncertainty_settings(policy)
    table = "\n".join(f"| {k} | {_fmt(v)} |" for k, v in unc.items()) or "| (none found in config.json) | |"
    # (How it explored is the policy's: config.json, the table above; online_config.json says whether it learned.)
    excerpt_keys = ("steps", "online_steps", "learn", "explore", "num_actors", "batch_size", "seed",
                    "optimizer", "dataset", "env")
    excerpt = {k: train[k] for k in excerpt_keys if k in train}
    if not excerpt:
        excerpt = policy
    return Template(template.read_text()).substitute(
        license=license,
        title=f"uncgrasp policy {repo_id}",
        policy_type=policy.get("type", "unknown"),
        steps=step if step is not None else train.get("steps", train.get("online_steps", "unknown")),
        dataset=f"[{dataset}](https://huggingface.co/datasets/{dataset})" if dataset else "not recorded",
        dataset_front_matter=f"datasets:\n- {dataset}" if dataset else "",
        created=datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        uncertainty_table=table,
        metrics_table=metrics_table(metrics or {}),
        train_config=json.dumps(excerpt, indent=2, default=str)[:6000],
        repo_id=repo_id,
    )


def dataset_summary(root: Path) -> dict:
    """Episode, frame and success counts of a LeRobotDataset v3 folder (read from its files)."""
    import pyarrow.parquet as pq

    root = Path(root)
    info = _read_json(root / "meta" / "info.json")
    rewards = []
    for f in sorted((root / "data").glob("*/*.parquet")):
        table = pq.read_table(f)
        if "next.reward" in table.column_names:
            rewards.extend(float(r[0] if isinstance(r, list) else r) for r in table.column("next.reward").to_pylist())
    tasks = []
    tasks_file = root / "meta" / "tasks.parquet"
    if tasks_file.is_file():
        t = pq.read_table(tasks_file)
        col = "task" if "task" in t.column_names else ("__index_level_0__" if "__index_level_0__" in t.column_names else None)
        if col is not None:
            tasks = [str(v) for v in t.column(col).to_pylist()]
    successes = int(sum(r > 0.5 for r in rewards))
    return {
        "episodes": info.get("total_episodes", 0),
        "frames": info.get("total_frames", len(rewards)),
        "successes": successes,
        "success_rate": successes / len(rewards) if rewards else math.nan,
        "tasks": tasks,
        "robot_type": info.get("robot_type") or "unknown",
        "codebase_version": info.get("codebase_version", "v3.0"),
    }


CELL_METADATA = "meta/uncgrasp_cell.json"  # the cell (camera calibration, workspace) a dataset was recorded in


def render_dataset_card(root: Path, repo_id: str, template: Path = DATASET_CARD, license: str = "apache-2.0") -> str:
    s = dataset_summary(root)
    cell = _read_json(Path(root) / CELL_METADATA)
    if cell:
        cam = cell.get("camera", {})
        calib = (
            f"Recorded in cell `{cell.get('name')}`; the camera pose in the robot base frame (T_base_camera) and "
            f"intrinsics are in `{CELL_METADATA}`: fx={cam.get('fx')}, fy={cam.get('fy')}, cx={cam.get('cx')}, "
            f"cy={cam.get('cy')}, hand-eye: {json.dumps(cell.get('hand_eye', 'not calibrated'))}."
        )
    else:
        calib = "No cell metadata was stored with this dataset."
    rate = "n/a" if math.isnan(s["success_rate"]) else f"{100 * s['success_rate']:.1f} %"
    return Template(template.read_text()).substitute(
        license=license,
        title=f"uncgrasp grasp episodes {repo_id}",
        robot_type=s["robot_type"],
        codebase_version=s["codebase_version"],
        episodes=s["episodes"],
        frames=s["frames"],
        successes=s["successes"],
        success_rate=rate,
        tasks=", ".join(f"`{t}`" for t in s["tasks"]) or "n/a",
        calibration=calib,
        repo_id=repo_id,
    )
