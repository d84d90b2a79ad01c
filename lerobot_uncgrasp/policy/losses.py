"""The critics' per-pixel losses on targets that carry no gradient (labels and grasp outcomes)."""

from __future__ import annotations

import torch
from torch import Tensor


class _QuantileHuber(torch.autograd.Function):
    """The quantile Huber loss with a hand-written gradient, one sample at a time.

    The eager form allocated about ten (B, N, K, ...) temporaries: at K = 100 on 48x48 crops each is
    33 MB, above glibc's largest mmap threshold, so every one was a fresh mmap with its page faults,
    and they made up a third of a dense step. Per sample they are 2.8 MB, reused from the heap, and
    the backward pass recomputes the gradient from (out, target) instead of keeping it."""

    @staticmethod
    def forward(ctx, out: Tensor, target: Tensor, taus: Tensor, kappa: float) -> Tensor:
        ctx.save_for_backward(out, target, taus)
        ctx.kappa = kappa
        loss = out.new_empty(out.shape[:2] + out.shape[3:])
        for b in range(out.shape[0]):
            u = target[b].unsqueeze(1) - out[b]  # (N, K, ...)
            clipped = u.clamp(-kappa, kappa)
            # H_kappa(u) = c^2 / 2 + kappa (|u| - |c|) with c = clamp(u, -kappa, kappa).
            huber = clipped.square().mul_(0.5).add_((u.abs() - clipped.abs_()).mul_(kappa))
            torch.mean(huber.mul_(torch.where(u < 0, 1.0 - taus, taus)), dim=1, out=loss[b])
        return loss.div_(kappa)

    @staticmethod
    def backward(ctx, grad: Tensor):
        out, target, taus = ctx.saved_tensors
        kappa, K = ctx.kappa, out.shape[2]
        grad_out = torch.empty_like(out)
        for b in range(out.shape[0]):
            u = target[b].unsqueeze(1) - out[b]
            # d loss / d out = -|tau - 1{u < 0}| clamp(u, -kappa, kappa) / (kappa K)
            weight = torch.where(u < 0, 1.0 - taus, taus).mul_(grad[b].unsqueeze(1) * (-1.0 / (kappa * K)))
            torch.mul(u.clamp_(-kappa, kappa), weight, out=grad_out[b])
        return grad_out, None, None, None


def quantile_huber_loss(out: Tensor, target: Tensor, taus: Tensor, kappa: float) -> Tensor:
    """QR-DQN's quantile Huber loss |tau - 1{u < 0}| H_kappa(u) / kappa of K quantile outputs out
    (B, N, K, ...) against a target (B, 1 or N, ...) without gradient, u = target - out, averaged over
    the K quantiles -> (B, N, ...). taus (K,) are the quantile levels."""
    if target.requires_grad:
        raise ValueError("quantile_huber_loss takes targets without gradient (labels, grasp outcomes)")
    if out.ndim < 3 or taus.shape != (out.shape[2],):
        raise ValueError(f"out must be (B, N, K, ...) with K = {taus.numel()} levels, got {tuple(out.shape)}")
    taus = taus.to(out.dtype).reshape(1, -1, *([1] * (out.ndim - 3)))  # broadcast on one sample (N, K, ...)
    return _QuantileHuber.apply(out, target, taus, float(kappa))
