"""The online data regime (issue 11): each agent's bootstrap view covers the pretraining batches too."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lerobot_uncgrasp.constants import OBS_COLOR
from lerobot_uncgrasp.online import learner as learner_module
from lerobot_uncgrasp.online.learner import offline_sampling_probabilities
from lerobot_uncgrasp.policy import UncGraspConfig

SMALL = dict(map_height=6, map_width=8, device="cpu", trunk_channels=[4, 8], trunk_blocks=1, head_hidden=4)
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_offline_views_are_bootstrap_views_deterministic_and_different_per_agent():
    n = 1200
    p0, p1 = (offline_sampling_probabilities(n, j, "poisson", seed=0) for j in (0, 1))
    assert np.allclose(p0, offline_sampling_probabilities(n, 0, "poisson", seed=0)) and p0.sum() == pytest.approx(1.0)
    assert not np.allclose(p0, p1)
    assert (p0 == 0).mean() == pytest.approx(np.exp(-1), abs=0.04)  # Poisson(1): a frame is left out w.p. 1/e
    assert np.allclose(offline_sampling_probabilities(n, 0, "none", seed=0), 1.0 / n)
    kept = offline_sampling_probabilities(n, 0, "bernoulli", seed=0, prob=0.25) > 0
    assert kept.mean() == pytest.approx(0.25, abs=0.04)


def test_a_learner_draws_its_pretraining_batches_from_its_own_view(monkeypatch):
    n = 40
    frames = {OBS_COLOR: torch.arange(n).reshape(n, 1, 1, 1).expand(n, 3, 6, 8).to(torch.uint8)}
    monkeypatch.setattr(learner_module, "load_offline_frames", lambda repo_id, root: frames)
    cfg = UncGraspConfig(**SMALL, ensemble_size=2, bootstrap="poisson")
    drawn = {}
    for agent in (0, 1):
        learner = learner_module.Learner(agent, cfg, None, replay=None, params=None, batch_size=12,
                                         offline_dataset={"root": "unused"}, offline_fraction=0.5, seed=3)
        seen = torch.cat([learner.offline_batch()[OBS_COLOR][:, 0, 0, 0] for _ in range(50)]).long()
        view = offline_sampling_probabilities(n, agent, "poisson", seed=3)
        assert set(seen.tolist()) <= set(np.flatnonzero(view > 0).tolist())  # never a frame outside its view
        drawn[agent] = set(seen.tolist())
    assert drawn[0] != drawn[1]
