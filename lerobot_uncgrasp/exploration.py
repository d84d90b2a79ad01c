"""How an actor chooses its grasps: one set of flags for every tool that acts and learns.

`uncgrasp-online` (the twin or the cell, with learners) and `uncgrasp-record` (the real cell) take
the same flat flags, `--strategy=ucb --uncertainty=epistemic --ucb_schedule=cosine --ucb_ratio=1`,
because their configs inherit `ExplorationSettings`. `apply_to` writes them into the policy's own
fields (`exploration`, `uncertainty`, `ucb_*`), which are what `select_action` reads.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot_uncgrasp.policy.uncertainty import UCB_SCHEDULES, UNCERTAINTY_KINDS

# `offline`: act greedily and never update; `sac`: sample the Gaussian policy (the baseline);
# `ucb`: argmax of Q + delta * V.
STRATEGIES = ("offline", "sac", "ucb")


@dataclass(kw_only=True)
class ExplorationSettings:
    strategy: str = "ucb"
    uncertainty: str = "epistemic"  # V for UCB: epistemic, aleatoric or total
    ucb_schedule: str = "cosine"  # `fixed` delta, or cosine decay ucb_ratio -> 0 over the run
    ucb_ratio: float = 1.0  # delta

    def validate_exploration(self) -> None:
        for name, value, choices in (("strategy", self.strategy, STRATEGIES),
                                     ("uncertainty", self.uncertainty, UNCERTAINTY_KINDS),
                                     ("ucb_schedule", self.ucb_schedule, UCB_SCHEDULES)):
            if value not in choices:
                raise ValueError(f"{name} must be one of {tuple(choices)}, got {value!r}")
        if not self.ucb_ratio >= 0:
            raise ValueError(f"ucb_ratio must be >= 0, got {self.ucb_ratio}")

    @property
    def explore(self) -> bool:
        """Whether the actor explores (sac, ucb) or acts greedily (offline)."""
        return self.strategy != "offline"

    def strategy_name(self) -> str:
        """`ucb/epistemic/cosine`, `sac` or `offline`: the task string of recorded episodes."""
        if self.strategy == "ucb":
            return f"ucb/{self.uncertainty}/{self.ucb_schedule}"
        return self.strategy

    def apply_to(self, policy_cfg, schedule_steps: int):
        """Write these settings into an UncGraspConfig (in place, returned); a cosine delta decays
        over `schedule_steps` (online: learner steps; recording: attempts)."""
        ucb = self.strategy == "ucb"
        policy_cfg.exploration = "sac" if self.strategy == "sac" else "ucb"
        policy_cfg.uncertainty = self.uncertainty
        policy_cfg.ucb_schedule = self.ucb_schedule if ucb else "fixed"
        policy_cfg.ucb_ratio = self.ucb_ratio if ucb else 0.0
        policy_cfg.ucb_schedule_steps = int(schedule_steps)
        return policy_cfg
