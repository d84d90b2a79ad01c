"""Ensemble uncertainty maps, UCB scores and the UCB ratio schedules (the paper's Sec. III-B/C).

The formulas follow the paper with its two typos fixed: the ensemble mean Q-bar is
the mean (1/N) over agents, and the inner sum of the QR aleatoric term runs over j = 1..N.
"""

from __future__ import annotations

import math

import torch

UNCERTAINTY_KINDS = ("epistemic", "aleatoric", "total")
UCB_SCHEDULES = ("fixed", "cosine")
# What UCB adds to Q: the variance V itself (the paper's Eq. 3.12 read literally) or its square root,
# which is in Q's own units (see `ucb_bonus_map`).
UCB_SCALES = ("variance", "std")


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


def ucb_bonus_map(v: torch.Tensor, scale: str) -> torch.Tensor:
    """The map U that UCB scales by delta, from a variance map V: `variance` -> V, `std` -> sqrt(V).

    V is a variance, in Q units squared: on rewards in [0, 1] it is ~20x smaller than its square root
    (measured on an offline MV checkpoint, docs/results/ucb_scale), so delta * V only breaks ties."""
    if scale == "variance":
        return v
    if scale == "std":
        return v.clamp_min(0.0).sqrt()
    raise ValueError(f"ucb_scale must be one of {UCB_SCALES}, got {scale!r}")


def ucb(q: torch.Tensor, u: torch.Tensor, delta: float) -> torch.Tensor:
    """Q_UCB = Q + delta * U (Eq. 3.12, U = V or its square root: `ucb_bonus_map`)."""
    return q + delta * u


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


# ------------------------------------------------------------------ per-decision diagnostics

TOP_K_GAP = 10  # the Q gap between the best and the 10th best candidate (issue 11's measure)


def _flat_argmax(scores: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
    """(B,) flat index of the best candidate of scores (B, H, W) (0 where there is none)."""
    B = scores.shape[0]
    masked = torch.where(candidates, scores, torch.full_like(scores, -torch.inf)).reshape(B, -1)
    return masked.argmax(dim=1)


def selection_diagnostics(q: torch.Tensor, u: torch.Tensor, member_q: torch.Tensor, candidates: torch.Tensor,
                          chosen: torch.Tensor, delta: float) -> dict[str, torch.Tensor]:
    """What exploration did to one decision per sample, and how large its bonus was against Q's spread.

    q (B, H, W) the ensemble's Q (at A_mu); u (B, H, W) the map UCB scales (`ucb_bonus_map`);
    member_q (B, N, H, W); candidates (B, H, W) bool, the pixels the policy may choose; chosen (B, 2)
    long, the pixel chosen (-1 for no grasp); delta the UCB ratio UCB explores with now (the scheduled
    one, also when this decision was greedy). Returns (B,) float tensors (NaN where no grasp):

    q_gap_chosen   best candidate Q minus Q at the chosen pixel (0 for a greedy choice)
    q_gap_10       best candidate Q minus the 10th best (the spread UCB must overcome to move)
    bonus_chosen   delta * U at the chosen pixel;   bonus_max  delta * max U over the candidates
    changed        1 if the chosen pixel is not the greedy (argmax Q) one
    ucb_changes    1 if argmax (Q + delta U) is not argmax Q on this map, whatever was executed
    member_std     the agents' spread (population std of their Q) at the chosen pixel
    member_std_mean  the same averaged over the candidates
    """
    B, H, W = q.shape
    flat_q = torch.where(candidates, q, torch.full_like(q, -torch.inf)).reshape(B, -1)
    k = min(TOP_K_GAP, H * W)
    top = flat_q.topk(k, dim=1).values  # (B, k), -inf past the last candidate
    n_cand = candidates.reshape(B, -1).sum(dim=1)
    kth = top.gather(1, (n_cand.clamp(1, k) - 1)[:, None])[:, 0]  # the 10th best, or the last there is
    best = top[:, 0]
    ok = (chosen >= 0).all(dim=1) & (n_cand > 0)
    b = torch.arange(B, device=q.device)
    r, c = chosen[:, 0].clamp_min(0), chosen[:, 1].clamp_min(0)
    greedy = _flat_argmax(q, candidates)
    ucb_pick = _flat_argmax(q + delta * u, candidates)
    spread = member_q.std(dim=1, unbiased=False)  # (B, H, W)
    cand_f = candidates.to(q.dtype)
    nan = torch.full((B,), torch.nan, dtype=q.dtype, device=q.device)
    out = {
        "q_chosen": q[b, r, c],
        "q_gap_chosen": best - q[b, r, c],
        "q_gap_10": best - kth,
        "u_chosen": u[b, r, c],
        "bonus_chosen": delta * u[b, r, c],
        "bonus_max": delta * torch.where(candidates, u, torch.full_like(u, -torch.inf)).reshape(B, -1).max(dim=1).values,
        "changed": ((r * W + c) != greedy).to(q.dtype),
        "ucb_changes": (ucb_pick != greedy).to(q.dtype),
        "member_std": spread[b, r, c],
        "member_std_mean": (spread * cand_f).sum(dim=(1, 2)) / cand_f.sum(dim=(1, 2)).clamp_min(1.0),
        "delta": torch.full((B,), float(delta), dtype=q.dtype, device=q.device),
    }
    return {key: torch.where(ok, value, nan) for key, value in out.items()}


def diagnostics_row(diagnostics: dict[str, torch.Tensor] | None, sample: int = 0) -> dict[str, float]:
    """One sample's `selection_diagnostics` as plain floats (for a log line or a CSV row)."""
    if not diagnostics:
        return {}
    return {key: float(value.reshape(-1)[sample]) for key, value in diagnostics.items()}


def summarize_diagnostics(rows: list[dict[str, float]]) -> dict[str, float]:
    """Run-level figures from per-decision rows (`diagnostics_row`, plus `refused` 0/1 where the cell
    said): the mean of every field over the decisions where it is finite (the rate for 0/1 fields),
    `bonus_over_gap_10` (mean bonus at the chosen pixel over the mean best-vs-10th Q gap), and
    `decisions`. An empty list gives {"decisions": 0}."""
    out: dict[str, float] = {"decisions": len(rows)}
    if not rows:
        return out
    keys = sorted({k for row in rows for k in row})
    for key in keys:
        values = [float(row[key]) for row in rows if key in row and math.isfinite(float(row[key]))]
        out[key] = sum(values) / len(values) if values else float("nan")
    if "refused" in out:
        out["refused_share"] = out.pop("refused")
    gap, bonus = out.get("q_gap_10", float("nan")), out.get("bonus_chosen", float("nan"))
    out["bonus_over_gap_10"] = bonus / gap if gap > 0 else float("nan")
    return out
