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
from lerobot.common.train_utils import get_step_checkpoint_dir, save_training_step, update_last_checkpoint
from lerobot.optim.optimizers import save_optimizer_state
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK, PRETRAINED_MODEL_DIR, TRAINING_STATE_DIR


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
    save_training_step(step, state_dir, batch_size=cfg.batch_size)
    for agent, opt_state in optimizer_states.items():
        d = state_dir / f"learner_{agent}"
        d.mkdir(parents=True, exist_ok=True)
        save_optimizer_state(None, d, optim_state_dict=opt_state)
    (state_dir / "online_state.json").write_text(json.dumps({"step": step, **online_state}, indent=2))
    shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)
    update_last_checkpoint(final)
    return final


def last_checkpoint(output_dir: Path) -> tuple[int, Path] | None:
    """(step, checkpoint dir) of `checkpoints/last`, or None if the run has none."""
    last = Path(output_dir) / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK
    if not last.exists():
        return None
    state = json.loads((last / TRAINING_STATE_DIR / "online_state.json").read_text())
    return int(state["step"]), last.resolve()


def list_checkpoints(output_dir: Path) -> list[tuple[int, Path]]:
    """Every finished checkpoint of a run (step, pretrained_model dir), in step order."""
    root = Path(output_dir) / CHECKPOINTS_DIR
    out = []
    for d in sorted(root.glob("[0-9]*")):
        if d.name.isdigit() and (d / PRETRAINED_MODEL_DIR / "config.json").exists():
            out.append((int(d.name), d / PRETRAINED_MODEL_DIR))
    return out
