"""Building the uncgrasp policies the online run needs: the acting ensemble and one-agent learners."""

from __future__ import annotations

import copy
from pathlib import Path

import torch


def build_ensemble(policy_cfg, pretrained_path: str | Path | None = None, device: str = "cpu"):
    """The N-agent UncGraspPolicy, loaded from `pretrained_path` (a `pretrained_model` folder) if given."""
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    cfg = copy.deepcopy(policy_cfg)
    cfg.device = device
    if pretrained_path is not None:
        policy = UncGraspPolicy.from_pretrained(str(pretrained_path), config=cfg)
    else:
        policy = UncGraspPolicy(cfg)
    return policy.to(device)


def build_agent(policy_cfg, ensemble, agent: int, device: str = "cpu"):
    """A one-agent policy (ensemble_size=1) holding agent `agent` of `ensemble`.

    The learner's policy sees no in-batch bootstrap: its bootstrap view comes from the replay."""
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    cfg = copy.deepcopy(policy_cfg)
    cfg.ensemble_size = 1
    cfg.bootstrap = "none"
    cfg.device = device
    single = UncGraspPolicy(cfg).to(device)
    single.load_agent_state_dict(0, ensemble.agent_state_dict(agent))
    return single


def make_processors(policy_cfg, pretrained_path: str | Path | None):
    """The policy's pre/post-processors: loaded from the checkpoint when there is one."""
    if pretrained_path is not None and (Path(pretrained_path) / "policy_preprocessor.json").exists():
        from lerobot.policies.factory import make_pre_post_processors

        return make_pre_post_processors(policy_cfg, pretrained_path=str(pretrained_path))
    from lerobot_uncgrasp.policy.processor_uncgrasp import make_uncgrasp_pre_post_processors

    return make_uncgrasp_pre_post_processors(policy_cfg)


def cpu_state(state: dict) -> dict:
    return {k: v.detach().to("cpu", copy=True) if isinstance(v, torch.Tensor) else v for k, v in state.items()}
