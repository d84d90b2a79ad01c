"""Online checkpoints in the layout `lerobot-train` writes, plus what resuming needs.

    <output_dir>/checkpoints/<step:06d>/pretrained_model/   config.json, model.safetensors,
                                                            processor JSONs, online_config.json
    <output_dir>/checkpoints/<step:06d>/training_state/     training_step.json, online_state.json,
                                                            learner_<j>/optimizer_state.safetensors ...
    <output_dir>/checkpoints/last -> <step:06d>

`pretrained_model` is a normal LeRobot checkpoint: `UncGraspPolicy.from_pretrained`,
`lerobot-eval --policy.path=...` and `uncgrasp-eval` load it.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import draccus
from lerobot.common.train_utils import get_step_checkpoint_dir, update_last_checkpoint
from lerobot.utils.constants import (
    CHECKPOINTS_DIR,
    LAST_CHECKPOINT_LINK,
    OPTIMIZER_PARAM_GROUPS,
    OPTIMIZER_STATE,
    PRETRAINED_MODEL_DIR,
    TRAINING_STATE_DIR,
    TRAINING_STEP,
)
from lerobot.utils.io_utils import write_json
from lerobot.utils.utils import flatten_dict
from safetensors.torch import save_file


def save_online_checkpoint(
    output_dir: Path,
    step: int,
    total_steps: int,
    cfg,
    policy,
    preprocessor,
    postprocessor,
    optimizer_states: dict[int, dict],
    online_state: dict,
) -> Path:
    """Write checkpoint `step` atomically (a temporary folder renamed into place) and point `last` at it."""
    final = get_step_checkpoint_dir(Path(output_dir), total_steps, step)
    tmp = final.with_name(final.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    pretrained = tmp / PRETRAINED_MODEL_DIR
    policy.save_pretrained(pretrained)
    preprocessor.save_pretrained(pretrained)
    postprocessor.save_pretrained(pretrained)
    with open(pretrained / "online_config.json", "w") as f, draccus.config_type("json"):
        draccus.dump(cfg, f, indent=2)
    state_dir = tmp / TRAINING_STATE_DIR
    state_dir.mkdir(parents=True, exist_ok=True)
    write_json({"step": step, "batch_size": cfg.batch_size}, state_dir / TRAINING_STEP)  # lerobot-train's file
    for agent, opt_state in optimizer_states.items():
        d = state_dir / f"learner_{agent}"
        d.mkdir(parents=True, exist_ok=True)
        save_optimizer_state_dict(opt_state, d)
    (state_dir / "online_state.json").write_text(json.dumps({"step": step, **online_state}, indent=2))
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)
    update_last_checkpoint(final)
    return final


def save_optimizer_state_dict(state: dict, save_dir: Path) -> None:
    """An optimizer's `state_dict()` in LeRobot's layout (`load_optimizer_state` reads it back):
    the learners send state dicts over Ray, not optimizers, so LeRobot's `save_optimizer_state`
    (which takes an optimizer since 0.7) cannot write them."""
    state = dict(state)
    param_groups = state.pop("param_groups")
    save_file(flatten_dict(state), save_dir / OPTIMIZER_STATE)
    write_json(param_groups, save_dir / OPTIMIZER_PARAM_GROUPS)


def last_checkpoint(output_dir: Path) -> tuple[int, Path] | None:
    """(step, checkpoint dir) of `checkpoints/last`, or None if the run has none. The checkpoint is
    verified before a run resumes from it (`CheckpointError` names a corrupt or truncated file)."""
    from lerobot_uncgrasp.hub.verify import read_json_file, verify_pretrained_model

    last = Path(output_dir) / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK
    if not last.exists():
        return None
    state = read_json_file(last / TRAINING_STATE_DIR / "online_state.json")
    verify_pretrained_model(last / PRETRAINED_MODEL_DIR)
    return int(state["step"]), last.resolve()


def list_checkpoints(output_dir: Path) -> list[tuple[int, Path]]:
    """Every finished checkpoint of a run (step, pretrained_model dir), in step order."""
    root = Path(output_dir) / CHECKPOINTS_DIR
    out = []
    for d in sorted(root.glob("[0-9]*")):
        if d.name.isdigit() and (d / PRETRAINED_MODEL_DIR / "config.json").exists():
            out.append((int(d.name), d / PRETRAINED_MODEL_DIR))
    return out
