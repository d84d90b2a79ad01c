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


def _transition_batch(B: int, H: int = 6, W: int = 8, seed: int = 0) -> dict:
    from lerobot_uncgrasp.constants import ACTION, GRASP_PIXEL, OBS_HEIGHT, OBS_MASK, REWARD

    g = torch.Generator().manual_seed(seed)
    return {
        OBS_COLOR: torch.randint(0, 255, (B, 3, H, W), generator=g).to(torch.uint8),
        OBS_HEIGHT: 0.05 * torch.rand(B, 1, H, W, generator=g),
        OBS_MASK: torch.ones(B, 1, H, W),
        ACTION: torch.cat([torch.zeros(B, 3), 0.3 * torch.rand(B, 2, generator=g) - 0.15], dim=1),
        GRASP_PIXEL: torch.stack([torch.randint(0, H, (B,), generator=g), torch.randint(0, W, (B,), generator=g)], dim=1),
        REWARD: torch.randint(0, 2, (B, 1), generator=g).float(),
    }


def test_the_ensemble_learner_takes_each_agents_own_step_clipped_per_agent():
    """One vectorised learner for N agents, with every agent's weight 1, moves each agent exactly as
    that agent's own learner does on the same batch, gradient clipping (active here) included."""
    from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS

    cfg = UncGraspConfig(**SMALL, ensemble_size=2, bootstrap="poisson", grad_clip_norm=1e-3)
    batches = [_transition_batch(5, seed=s) for s in range(3)]

    def learner(**kw):
        torch.manual_seed(11)  # the same fresh ensemble for every learner
        return learner_module.Learner(policy_cfg=cfg, init_path=None, replay=None, params=None, **kw)

    ens = learner(agent=0, ensemble=True)
    singles = [learner(agent=j) for j in range(2)]
    for b in batches:
        ens.train_step({**b, BOOTSTRAP_WEIGHTS: torch.ones(5, 2)})
        for s in singles:
            s.train_step(dict(b))
    for j, s in enumerate(singles):
        mine, theirs = ens.policy.agent_state_dict(j), s.policy.agent_state_dict(0)
        for name in mine:
            torch.testing.assert_close(mine[name], theirs[name], rtol=1e-5, atol=1e-6, msg=name)
    # The checkpoint layout is the one-agent learners': per agent the same optimizer state.
    for j, state in enumerate(ens.optimizer_states()):
        theirs = singles[j].optimizer.state_dict()["state"]
        for k, st in state["state"].items():
            for name, v in st.items():
                torch.testing.assert_close(torch.as_tensor(v), torch.as_tensor(theirs[k][name]), rtol=1e-5, atol=1e-7)


def test_ensemble_optimizer_states_split_and_merge_back():
    cfg = UncGraspConfig(**SMALL, ensemble_size=3)
    torch.manual_seed(0)
    ens = learner_module.Learner(0, cfg, None, replay=None, params=None, ensemble=True)
    from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS

    ens.train_step({**_transition_batch(4), BOOTSTRAP_WEIGHTS: torch.rand(4, 3)})
    state = ens.optimizer.state_dict()
    merged = learner_module.merge_optimizer_states(learner_module.split_optimizer_state(state, 3))
    for k, st in state["state"].items():
        for name, v in st.items():
            assert torch.equal(torch.as_tensor(merged["state"][k][name]), torch.as_tensor(v))


def test_an_agent_left_out_of_a_sample_by_its_view_does_not_move():
    from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS

    cfg = UncGraspConfig(**SMALL, ensemble_size=2)
    torch.manual_seed(0)
    ens = learner_module.Learner(0, cfg, None, replay=None, params=None, ensemble=True)
    before = [ens.policy.agent_state_dict(j) for j in range(2)]
    ens.train_step({**_transition_batch(4), BOOTSTRAP_WEIGHTS: torch.tensor([[1.0, 0.0]] * 4)})
    after = [ens.policy.agent_state_dict(j) for j in range(2)]
    assert all(torch.equal(before[1][k], after[1][k]) for k in before[1])
    assert not all(torch.equal(before[0][k], after[0][k]) for k in before[0])


def test_a_bf16_learner_runs_its_forward_under_autocast_and_keeps_float32_weights():
    cfg = UncGraspConfig(**SMALL, ensemble_size=2)
    seen = {}
    learners = {}
    for mp in ("no", "bf16"):
        torch.manual_seed(0)
        learner = learner_module.Learner(0, cfg, None, replay=None, params=None, ensemble=True, mixed_precision=mp)
        forward = learner.policy.forward

        def recording_forward(batch, _forward=forward, _mp=mp):
            seen[_mp] = torch.is_autocast_enabled("cpu") and torch.get_autocast_dtype("cpu") == torch.bfloat16
            return _forward(batch)

        learner.policy.forward = recording_forward
        learners[mp] = learner.train_step(_transition_batch(4))["loss"]
        assert all(p.dtype == torch.float32 for p in learner.policy.parameters())
    assert seen == {"no": False, "bf16": True}
    assert learners["bf16"] == pytest.approx(learners["no"], rel=2e-2, abs=2e-3)
    with pytest.raises(ValueError, match="mixed_precision must be one of"):
        learner_module.Learner(0, cfg, None, replay=None, params=None, mixed_precision="fp16")


class _InProcessRemote:
    """A stand-in for Ray's remote-call boundary (`actor.method.remote(...)`, resolved by a patched
    `ray.get`) over the real ParameterBuffer, so that a learner's restart runs in this process."""

    def __init__(self, target):
        self._target = target

    def __getattr__(self, name):
        method = getattr(self._target, name)
        return type("RemoteMethod", (), {"remote": staticmethod(method)})()


@pytest.mark.parametrize("published_step, checkpoint_written", [(12, True), (13, False)])
def test_a_learner_restarted_at_a_checkpoint_step_deposits_that_checkpoint(monkeypatch, published_step, checkpoint_written):
    """Killed after publishing a checkpoint step's weights but before depositing its snapshot, a restarted
    learner resumes at that step and would never deposit it again: the run lost that checkpoint (seen in
    test_online_run's killed-learner run on a loaded machine). It deposits it on restart; between checkpoint
    steps it deposits nothing."""
    import ray

    from lerobot_uncgrasp.online.parameters import ParameterBuffer

    monkeypatch.setattr(ray, "get", lambda refs: refs)
    cfg = UncGraspConfig(**SMALL, ensemble_size=2)
    buffer = ParameterBuffer(num_agents=2)
    torch.manual_seed(0)
    first = learner_module.Learner(1, cfg, None, replay=None, params=None)
    buffer.push(0, published_step, {"w": 0})
    buffer.deposit_snapshot(0, 12, {"w": 0}, {})  # the other agent's learner delivered step 12
    buffer.push(1, published_step, first._agent_state(0))  # ... this one published its weights, then died
    restarted = learner_module.Learner(1, cfg, None, replay=None, params=_InProcessRemote(buffer), checkpoint_every=6)
    assert restarted.restarted and restarted.step == published_step
    snapshot = buffer.take_snapshot()
    assert (snapshot is not None) == checkpoint_written
    if checkpoint_written:
        step, states = snapshot
        assert step == 12 and set(states) == {0, 1}
        for name, value in states[1][0].items():
            assert torch.equal(value, first._agent_state(0)[name]), name
