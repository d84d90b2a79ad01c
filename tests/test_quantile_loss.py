"""What the QR critic's quantile Huber loss makes its K heads fit on 0/1 grasp outcomes.

With rewards in [0, 1] every residual is at most 1, so at the default `huber_kappa = 1` the loss never leaves
its quadratic branch: the heads fit *expectiles* of the outcome, not quantiles. A small kappa gives the
quantile (pinball) loss. docs/results/quantiles/report.md gives what that does to Q and the aleatoric variance.
The loss's one-pass form and the actor's collapsed Q row are checked against their eager definitions."""

import pytest
import torch
from small_nets import STRIDE4_NET

from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
from lerobot_uncgrasp.policy.losses import quantile_huber_loss
from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy
from lerobot_uncgrasp.policy.nets import EnsembleConvSAC

K, P = 10, 0.3  # heads, the success probability of the outcomes


def _fitted_heads(kappa: float) -> tuple[torch.Tensor, torch.Tensor]:
    """K free head values fitted by Adam to Bernoulli(P) outcomes with the policy's own critic loss, and the
    policy's quantile levels tau: both (K,)."""
    policy = UncGraspPolicy(UncGraspConfig(critic="qr", num_quantiles=K, huber_kappa=kappa, ensemble_size=1,
                                           map_height=6, map_width=8, device="cpu", **STRIDE4_NET))
    g = torch.Generator().manual_seed(0)
    heads = torch.full((K,), 0.5, requires_grad=True)
    opt = torch.optim.Adam([heads], lr=0.01)
    for _ in range(1500):
        outcomes = (torch.rand(256, generator=g) < P).float()
        out = heads.expand(256, 1, K)  # (B, N, K)
        loss = policy._critic_pixel_loss(out, outcomes.reshape(256, 1)).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return heads.detach(), policy.quantile_taus


def test_at_kappa_one_the_heads_fit_expectiles_of_the_outcome():
    heads, taus = _fitted_heads(1.0)
    expectiles = taus * P / (taus * P + (1 - taus) * (1 - P))  # the tau-expectile of Bernoulli(P)
    assert torch.allclose(heads, expectiles, atol=0.04), (heads, expectiles)
    # Their mean is pulled toward 0.5 and their spread is a third of the outcome's variance.
    assert heads.mean() > P + 0.04
    assert heads.var(unbiased=False) < 0.5 * P * (1 - P)


def test_a_small_kappa_fits_quantiles_whose_mean_and_spread_are_the_outcomes():
    heads, taus = _fitted_heads(0.01)
    quantiles = (taus > 1 - P).float()  # the tau-quantile of Bernoulli(P)
    assert torch.allclose(heads, quantiles, atol=0.1), (heads, quantiles)
    assert abs(heads.mean().item() - P) < 0.03
    assert abs(heads.var(unbiased=False).item() - P * (1 - P)) < 0.04


def _eager_quantile_huber(out, target, taus, kappa):
    """QR-DQN's loss as written in the paper's notation, every term a new tensor."""
    u = target.unsqueeze(2) - out
    huber = torch.where(u.abs() <= kappa, 0.5 * u.square(), kappa * (u.abs() - 0.5 * kappa))
    levels = taus.reshape(1, 1, -1, *([1] * (out.ndim - 3)))
    return ((levels - (u < 0).to(out.dtype)).abs() * huber / kappa).mean(dim=2)


@pytest.mark.parametrize("kappa", [1.0, 0.1])  # 0.1: residuals on both sides of the Huber knee
@pytest.mark.parametrize("shape", [(3, 2, 7, 5, 6), (4, 3, 7)])  # dense maps, or one pixel per sample
def test_the_one_pass_quantile_loss_and_its_gradient_equal_the_eager_definition(kappa, shape):
    g = torch.Generator().manual_seed(0)
    taus = (2 * torch.arange(7, dtype=torch.float64) + 1) / 14
    out = (torch.rand(shape, generator=g, dtype=torch.float64) * 1.4 - 0.2).requires_grad_()
    target = torch.rand(shape[0], 1, *shape[3:], generator=g, dtype=torch.float64)
    upstream = torch.rand(shape[:2] + shape[3:], generator=g, dtype=torch.float64)
    losses, grads = [], []
    for loss_fn in (quantile_huber_loss, _eager_quantile_huber):
        loss = loss_fn(out, target, taus, kappa)
        (grad,) = torch.autograd.grad((loss * upstream).sum(), out)
        losses.append(loss)
        grads.append(grad)
    assert torch.allclose(losses[0], losses[1], atol=1e-12)
    assert torch.allclose(grads[0], grads[1], atol=1e-12)
    with pytest.raises(ValueError, match="without gradient"):
        quantile_huber_loss(out, out[:, :1, 0].detach().requires_grad_(), taus, kappa)


@pytest.mark.parametrize("readout", ["mean", "first"])
def test_the_collapsed_q_row_gives_the_critics_q_and_its_input_gradient(readout):
    torch.manual_seed(0)
    N, outputs, B, H, W = 2, 5, 3, 4, 6
    model = EnsembleConvSAC(N, outputs, trunk_channels=[4], trunk_blocks=0, head_hidden=8, max_tilt=0.5,
                            q_readout=readout).double()
    readout_q = (lambda out: out.mean(dim=2)) if readout == "mean" else (lambda out: out[:, :, 0])
    features = torch.randn(B, N * 8, H, W, dtype=torch.float64, requires_grad=True)
    action = torch.rand(B, N, 2, H, W, dtype=torch.float64) - 0.5
    upstream = torch.rand(B, N, H, W, dtype=torch.float64)
    q_row = model.critic_q(features, action, detach_weights=True)
    q_all = readout_q(model.critic(features, action, detach_weights=True))
    assert torch.allclose(q_row, q_all, atol=1e-12)
    grad_row, grad_all = (torch.autograd.grad((q * upstream).sum(), features)[0] for q in (q_row, q_all))
    assert torch.allclose(grad_row, grad_all, atol=1e-12)
    emb = torch.randn(B, N * model.embedding_channels, H, W, dtype=torch.float64)
    pixels, pixel_action = torch.tensor([[0, 1], [3, 5], [2, 2]]), torch.rand(B, 2, dtype=torch.float64) - 0.5
    assert torch.allclose(model.critic_q_at(emb, pixels, pixel_action), readout_q(model.critic_at(emb, pixels, pixel_action)),
                          atol=1e-12)
