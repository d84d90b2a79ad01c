"""The paper's uncertainty formulas (typos fixed) against hand-computed values, UCB and its schedules."""

import math

import pytest
import torch

from lerobot_uncgrasp.policy.uncertainty import mv_uncertainty, qr_uncertainty, ucb, ucb_delta, uncertainty_map


def test_mv_uncertainty_matches_hand_computed_values():
    # Two agents, one pixel: Q = (0.2, 0.6), Var = (0.01, 0.03).
    member_q = torch.tensor([0.2, 0.6]).reshape(1, 2, 1, 1)
    member_var = torch.tensor([0.01, 0.03]).reshape(1, 2, 1, 1)
    maps = mv_uncertainty(member_q, member_var)
    assert maps["q"].shape == (1, 1, 1)
    assert maps["q"].item() == pytest.approx(0.4)  # the mean (1/N), not the sum, over agents
    assert maps["v_epistemic"].item() == pytest.approx((0.2**2 + 0.2**2) / 2)
    assert maps["v_aleatoric"].item() == pytest.approx(0.02)
    assert maps["v_total"].item() == pytest.approx(0.06)


def test_qr_uncertainty_matches_hand_computed_values():
    # Two agents x two quantiles, one pixel: agent 0 = (0.0, 0.4), agent 1 = (0.2, 1.0).
    quantiles = torch.tensor([[0.0, 0.4], [0.2, 1.0]]).reshape(1, 2, 2, 1, 1)
    maps = qr_uncertainty(quantiles)
    # Per-quantile means over agents: 0.1 and 0.7; Q = 0.4.
    assert maps["q"].item() == pytest.approx(0.4)
    assert maps["v_epistemic"].item() == pytest.approx((0.01 + 0.01 + 0.09 + 0.09) / 4)
    assert maps["v_aleatoric"].item() == pytest.approx((0.09 + 0.09) / 2)  # inner mean over j = 1..N
    assert maps["v_total"].item() == pytest.approx(0.05 + 0.09)


def test_agreeing_agents_have_no_epistemic_uncertainty():
    q = torch.rand(2, 1, 3, 4).expand(2, 3, 3, 4)
    assert torch.allclose(mv_uncertainty(q, torch.ones_like(q))["v_epistemic"], torch.zeros(2, 3, 4))
    quantiles = torch.rand(2, 1, 5, 3, 4).expand(2, 3, 5, 3, 4)
    assert torch.allclose(qr_uncertainty(quantiles)["v_epistemic"], torch.zeros(2, 3, 4), atol=1e-7)


def test_uncertainty_map_and_ucb():
    maps = {"q": torch.tensor([1.0]), "v_epistemic": torch.tensor([2.0]), "v_aleatoric": torch.tensor([3.0]), "v_total": torch.tensor([5.0])}
    assert uncertainty_map(maps, "aleatoric").item() == 3.0
    assert ucb(maps["q"], uncertainty_map(maps, "total"), 0.5).item() == pytest.approx(3.5)
    with pytest.raises(ValueError, match="uncertainty must be one of"):
        uncertainty_map(maps, "bogus")


def test_fixed_and_cosine_delta_schedules():
    assert ucb_delta("fixed", 1.0, 0, 100) == 1.0
    assert ucb_delta("fixed", 0.7, 10_000, 100) == 0.7
    assert ucb_delta("cosine", 1.0, 0, 100) == pytest.approx(1.0)
    assert ucb_delta("cosine", 1.0, 50, 100) == pytest.approx(0.5)
    assert ucb_delta("cosine", 1.0, 25, 100) == pytest.approx(0.5 * (1 + math.cos(math.pi / 4)))
    assert ucb_delta("cosine", 1.0, 100, 100) == pytest.approx(0.0, abs=1e-12)
    assert ucb_delta("cosine", 1.0, 500, 100) == pytest.approx(0.0, abs=1e-12)
    assert ucb_delta("cosine", 2.0, 50, 100) == pytest.approx(1.0)
    deltas = [ucb_delta("cosine", 1.0, t, 100) for t in range(0, 101, 10)]
    assert all(a > b for a, b in zip(deltas, deltas[1:], strict=False))
    with pytest.raises(ValueError, match="ucb_schedule"):
        ucb_delta("linear", 1.0, 0, 100)
    with pytest.raises(ValueError, match="total_steps"):
        ucb_delta("cosine", 1.0, 0, 0)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="member_q and member_var"):
        mv_uncertainty(torch.zeros(1, 2, 3, 3), torch.zeros(1, 3, 3, 3))
    with pytest.raises(ValueError, match="member_quantiles"):
        qr_uncertainty(torch.zeros(2, 2))
