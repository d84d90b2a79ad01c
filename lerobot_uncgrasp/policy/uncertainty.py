"""Ensemble uncertainty maps, UCB scores and the UCB ratio schedules (the paper's Sec. III-B/C).

The formulas follow the paper with its two typos fixed: the ensemble mean Q-bar is
the mean (1/N) over agents, and the inner sum of the QR aleatoric term runs over j = 1..N.
"""

from __future__ import annotations

import math

import torch

UNCERTAINTY_KINDS = ("epistemic", "aleatoric", "total")
UCB_SCHEDULES = ("fixed", "cosine")


def mv_uncertainty(member_q: torch.Tensor, member_var: torch.Tensor) -> dict[str, torch.Tensor]:
    """MV-ConvSACs. member_q, member_var (B, N, H, W) -> q, v_epistemic, v_aleatoric, v_total (B, H, W).

    V_ale = mean_j Var_j;  V_epi = mean_j (Q_j - Q-bar)^2 with Q-bar = mean_j Q_j;  V_all = V_ale + V_epi.
    """
    if member_q.shape != member_var.shape or member_q.ndim < 2:
        raise ValueError(f"member_q and member_var must both be (B, N, ...), got {tuple(member_q.shape)} and {tuple(member_var.shape)}")
    q = member_q.mean(dim=1)
    v_epistemic = (member_q - q.unsqueeze(1)).square().mean(dim=1)
    v_aleatoric = member_var.mean(dim=1)
    return {"q": q, "v_epistemic": v_epistemic, "v_aleatoric": v_aleatoric, "v_total": v_aleatoric + v_epistemic}


def qr_uncertainty(member_quantiles: torch.Tensor) -> dict[str, torch.Tensor]:
    """QR-ConvSACs. member_quantiles (B, N, K, H, W) -> q, v_epistemic, v_aleatoric, v_total (B, H, W).

    Q = mean_{k,j} Q_kj;  V_epi = mean_{k,j} (Q_kj - mean_j Q_kj)^2;  V_ale = mean_k (mean_j Q_kj - Q)^2.
    """
    if member_quantiles.ndim < 3:
        raise ValueError(f"member_quantiles must be (B, N, K, ...), got {tuple(member_quantiles.shape)}")
    agent_mean = member_quantiles.mean(dim=1)  # (B, K, ...): mean over agents of each quantile
    q = agent_mean.mean(dim=1)
    v_epistemic = (member_quantiles - agent_mean.unsqueeze(1)).square().mean(dim=(1, 2))
    v_aleatoric = (agent_mean - q.unsqueeze(1)).square().mean(dim=1)
    return {"q": q, "v_epistemic": v_epistemic, "v_aleatoric": v_aleatoric, "v_total": v_aleatoric + v_epistemic}


def uncertainty_map(maps: dict[str, torch.Tensor], kind: str) -> torch.Tensor:
    """The map UCB uses: `kind` in UNCERTAINTY_KINDS picks v_epistemic, v_aleatoric or v_total."""
    if kind not in UNCERTAINTY_KINDS:
        raise ValueError(f"uncertainty must be one of {UNCERTAINTY_KINDS}, got {kind!r}")
    return maps[f"v_{kind}"]


def ucb(q: torch.Tensor, v: torch.Tensor, delta: float) -> torch.Tensor:
    """Q_UCB = Q + delta * V (Eq. 3.12)."""
    return q + delta * v


def ucb_delta(schedule: str, ratio: float, step: int, total_steps: int) -> float:
    """The UCB ratio at online step `step`: `fixed` -> ratio; `cosine` -> ratio * (1 + cos(pi t/T)) / 2,
    decaying from ratio to 0 over `total_steps` steps and staying at 0 after."""
    if schedule == "fixed":
        return float(ratio)
    if schedule == "cosine":
        if total_steps <= 0:
            raise ValueError(f"the cosine UCB schedule needs total_steps > 0, got {total_steps}")
        progress = min(max(step, 0) / total_steps, 1.0)
        return float(ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))
    raise ValueError(f"ucb_schedule must be one of {UCB_SCHEDULES}, got {schedule!r}")
