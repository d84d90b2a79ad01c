"""What the QR critic's quantile Huber loss makes its K heads fit on 0/1 grasp outcomes.

With rewards in [0, 1] every residual is at most 1, so at the default `huber_kappa = 1` the loss never leaves
its quadratic branch: the heads fit *expectiles* of the outcome, not quantiles. A small kappa gives the
quantile (pinball) loss. docs/results/quantiles/report.md gives what that does to Q and the aleatoric variance."""

import torch

from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

SMALL_NET = dict(trunk_channels=[4, 6, 8], trunk_blocks=1, head_hidden=8)
K, P = 10, 0.3  # heads, the success probability of the outcomes


def _fitted_heads(kappa: float) -> tuple[torch.Tensor, torch.Tensor]:
    """K free head values fitted by Adam to Bernoulli(P) outcomes with the policy's own critic loss, and the
    policy's quantile levels tau: both (K,)."""
    policy = UncGraspPolicy(UncGraspConfig(critic="qr", num_quantiles=K, huber_kappa=kappa, ensemble_size=1,
                                           map_height=6, map_width=8, device="cpu", **SMALL_NET))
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
