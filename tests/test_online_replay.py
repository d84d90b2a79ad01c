"""The replay in process (no Ray): pacing, bootstrap views, idempotent writes, restart from disk;
the parameter buffer's snapshots; the online config's checks."""

import numpy as np
import pytest

from lerobot_uncgrasp.constants import GRASP_PIXEL, OBS_COLOR, REWARD
from lerobot_uncgrasp.datasets.episodes import GraspAttempt
from lerobot_uncgrasp.online.parameters import ParameterBuffer
from lerobot_uncgrasp.online.replay import Replay, bootstrap_weights
from lerobot_uncgrasp.perception import TopDownMaps

H, W = 8, 12


def attempt(i: int) -> GraspAttempt:
    rng = np.random.default_rng(i)
    maps = TopDownMaps(rng.integers(0, 256, (H, W, 3), dtype=np.uint8), (rng.random((H, W)) * 0.1).astype(np.float32),
                       np.ones((H, W), bool))
    return GraspAttempt(maps=maps, action=np.array([0.5, 0.0, 0.02, 0.0, 0.0], np.float32), success=i % 2 == 0,
                        pixel=(i % H, i % W), q=0.5, uncertainty=0.1)


def test_pacing_throttles_actors_and_learners(tmp_path):
    r = Replay(tmp_path / "replay", (H, W), num_actors=1, num_agents=2, train_ratio=6, max_lead_grasps=2, max_grasps=5)
    assert r.may_act() == (True, False)
    batch, n = r.sample(0, 4, learner_step=0)
    assert batch is None and n == 0  # nothing to learn from yet
    r.add(0, 0, attempt(0))
    r.add(0, 1, attempt(1))
    assert r.may_act() == (False, False)  # 2 grasps ahead of learners at step 0: actors wait
    batch, n = r.sample(0, 4, learner_step=11)
    assert batch is not None and n == 2 and batch[OBS_COLOR].shape == (4, 3, H, W) and batch[REWARD].shape == (4, 1)
    assert batch[GRASP_PIXEL].dtype == np.int64
    assert r.sample(0, 4, learner_step=12)[0] is None  # 12 = 6 x 2 grasps: the learner must wait
    r.report_learner_step(1, 12)
    r.report_learner_step(0, 12)
    assert r.may_act() == (True, False)  # learners caught up: actors may act again
    for i in range(2, 5):
        r.add(0, i, attempt(i))
    assert r.may_act() == (False, True)  # grasp budget spent: the run is over


def test_add_is_idempotent_and_replay_reloads_from_disk(tmp_path):
    r = Replay(tmp_path / "replay", (H, W), num_actors=2, num_agents=1)
    r.add(0, 0, attempt(0))
    r.add(0, 0, attempt(0))  # a retried call after a replay restart: not duplicated
    r.add(1, 0, attempt(1))
    r.add(0, 1, attempt(2))
    assert r.size == 3
    with pytest.raises(ValueError, match="expected 2"):
        r.add(0, 5, attempt(5))
    assert r.end_bin(0, bins_before=0) == 1
    assert r.end_bin(0, bins_before=0) == 1  # retried: no second (empty) episode
    r2 = Replay(tmp_path / "replay", (H, W), num_actors=2, num_agents=1)  # a restarted replay
    assert r2.size == 3 and r2.bins_done(0) == 1 and r2.pending(1) == 1 and r2.num_attempts(0) == 2
    assert r2.stats()["successes"] == r.stats()["successes"]


def test_bootstrap_views_are_deterministic_and_differ_between_agents():
    idx = np.arange(200)
    a0 = bootstrap_weights(idx, 0, "poisson", seed=3)
    assert np.array_equal(a0, bootstrap_weights(idx, 0, "poisson", seed=3))
    assert not np.array_equal(a0, bootstrap_weights(idx, 1, "poisson", seed=3))
    assert 0.7 < a0.mean() < 1.3 and (a0 == 0).any()
    b = bootstrap_weights(idx, 0, "bernoulli", seed=3)
    assert set(np.unique(b)) <= {0.0, 2.0}
    assert np.all(bootstrap_weights(idx, 0, "none", seed=3) == 1)


def test_the_replay_honours_the_policys_bootstrap_prob(tmp_path):
    """`--policy.bootstrap_prob` reaches the learners' views: kept with p, weight 1/p."""
    idx = np.arange(2000)
    kept = bootstrap_weights(idx, 0, "bernoulli", seed=3, prob=0.8)
    assert set(np.unique(kept)) == {0.0, 1.25} and 0.75 < (kept > 0).mean() < 0.85
    r = Replay(tmp_path / "replay", (H, W), num_agents=2, bootstrap="bernoulli", bootstrap_prob=0.2)
    for s in range(40):
        r.add(0, s, attempt(s))
    assert 0.05 < (r._weights > 0).mean() < 0.4  # about 1 in 5 transitions in each view, not 1 in 2
    with pytest.raises(ValueError, match="bootstrap_prob"):
        bootstrap_weights(idx, 0, "bernoulli", seed=3, prob=0.0)


def test_the_ensemble_learners_batch_carries_every_agents_view_as_weights(tmp_path):
    from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS

    r = Replay(tmp_path / "replay", (H, W), num_agents=3, train_ratio=6, seed=5)
    for s in range(10):
        r.add(0, s, attempt(s))
    batch, n = r.sample_ensemble(16, learner_step=7)
    assert n == 10 and batch[BOOTSTRAP_WEIGHTS].shape == (16, 3) and batch[OBS_COLOR].shape == (16, 3, H, W)
    # each row is the drawn transition's weight in each agent's view (the transition is found by its pixel)
    for row, pixel in zip(batch[BOOTSTRAP_WEIGHTS], batch[GRASP_PIXEL], strict=True):
        i = next(i for i in range(10) if tuple(attempt(i).pixel) == tuple(pixel))
        assert np.array_equal(row, [bootstrap_weights(np.array([i]), j, "poisson", seed=5)[0] for j in range(3)])
    assert all(r.learner_steps[j] == 7 for j in range(3))  # the pace is kept for all agents at once
    assert r.sample_ensemble(16, learner_step=60)[0] is None  # 60 = 6 x 10 grasps


def test_parameter_buffer_versions_and_complete_snapshots():
    p = ParameterBuffer(num_agents=2)
    assert p.pull(0) is None
    v = p.push(0, 10, {"w": 1})
    assert p.pull(0)[0] == v and p.pull(v) is None
    p.push(0, 5, {"w": 0})  # an older step (a restarted learner) never overwrites newer weights
    assert p.latest(0) == (10, {"w": 1})
    p.deposit_snapshot(0, 500, {"w": 1}, {"opt": 1})
    assert p.take_snapshot() is None  # agent 1 has not delivered step 500
    p.deposit_snapshot(1, 500, {"w": 2}, {"opt": 2})
    step, per_agent = p.take_snapshot()
    assert step == 500 and set(per_agent) == {0, 1} and p.take_snapshot() is None


def test_online_config_rejects_contradictions(tmp_path):
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

    good = dict(policy=UncGraspConfig(), env=UncGraspBinEnvConfig(task="hard"), output_dir=tmp_path)
    OnlineConfig(**good).validate()
    for bad, match in [({"train_ratio": 0}, "train_ratio"), ({"offline_fraction": 0.5}, "offline_dataset"),
                       ({"output_dir": None}, "output_dir"), ({"collect_grasps": 0}, "collect_grasps"),
                       ({"mixed_precision": "fp16"}, "mixed_precision must be one of"),
                       ({"env": UncGraspBinEnvConfig(map_height=48, map_width=64)}, "--env.map_height=96")]:
        with pytest.raises(ValueError, match=match):
            OnlineConfig(**{**good, **bad}).validate()
    assert OnlineConfig(**good, online_steps=3000, train_ratio=6).max_grasps == 500
    assert OnlineConfig(**good, learn=False, collect_grasps=7).max_grasps == 7


def test_exploration_is_the_policys_and_the_run_only_switches_it(tmp_path):
    """One definition: `uncgrasp-online` has no exploration fields of its own; its actors explore
    as the policy config says, or act greedily with `explore=false`."""
    import dataclasses

    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

    names = {f.name for f in dataclasses.fields(OnlineConfig)}
    assert not names & {"strategy", "exploration", "uncertainty", "ucb_ratio", "ucb_schedule", "bootstrap"}
    policy = UncGraspConfig(exploration="ucb", uncertainty="total", ucb_ratio=2.0, ucb_schedule="fixed")
    online = OnlineConfig(policy=policy, output_dir=tmp_path)
    assert online.strategy_name == "ucb/total/fixed"
    assert OnlineConfig(policy=policy, output_dir=tmp_path, explore=False).strategy_name == "greedy"
    assert OnlineConfig(policy=UncGraspConfig(exploration="sac"), output_dir=tmp_path).strategy_name == "sac"


def test_actors_asking_at_once_never_overshoot_the_grasp_budget(tmp_path):
    r = Replay(tmp_path / "replay", (H, W), num_actors=2, num_agents=0, max_grasps=2)
    assert r.may_act(0) == (True, False) and r.may_act(1) == (True, False)  # two grasps in flight
    assert r.may_act(0) == (True, False)  # asking again keeps actor 0's own slot
    r.add(0, 0, attempt(0))
    assert r.may_act(0) == (False, False)  # the last grasp is in flight on actor 1: wait
    r.add(1, 0, attempt(1))
    assert r.may_act(0) == (False, True) and r.may_act(1) == (False, True) and r.size == 2
