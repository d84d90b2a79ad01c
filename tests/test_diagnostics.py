"""Per-decision diagnostics (the UCB bonus against the Q gap, whether exploration changed the choice, the
agents' spread), the UCB scale, actions the cell always accepts, and no refused grasp asked for twice in a
scene by the evaluation loop or an online actor."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from small_nets import TWO_LEVEL_NET

from lerobot_uncgrasp.cell.grasp import GraspCommand, check_grasp
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.perception import TopDownMaps
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy
from lerobot_uncgrasp.policy.nets import squash_tilt
from lerobot_uncgrasp.policy.uncertainty import (
    diagnostics_row,
    selection_diagnostics,
    summarize_diagnostics,
    ucb_bonus_map,
)

H, W = 24, 32
SMALL = dict(map_height=H, map_width=W, device="cpu", **TWO_LEVEL_NET)
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def maps_batch(seed: int = 3) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {OBS_COLOR: torch.rand(1, 3, H, W, generator=g), OBS_HEIGHT: torch.rand(1, 1, H, W, generator=g) * 0.05,
            OBS_MASK: torch.ones(1, 1, H, W)}


# ---------------------------------------------------------------- the diagnostics by hand
def test_selection_diagnostics_by_hand():
    q = torch.zeros(2, 3, 4)
    q[0].view(-1)[:12] = torch.arange(12, dtype=torch.float32) / 10  # best 1.1 at (2, 3), 10th best 0.2
    q[1] = q[0]
    u = torch.zeros(2, 3, 4)
    u[0, 0, 0] = 2.0  # delta * U = 1.0 at (0, 0): Q + delta U = 1.0 < 1.1, UCB keeps the greedy pixel
    u[1, 0, 0] = 4.0  # 2.0: UCB moves to (0, 0)
    member_q = torch.stack([q - 0.1, q + 0.1], dim=1)  # population std 0.1 everywhere
    candidates = torch.ones(2, 3, 4, dtype=torch.bool)
    chosen = torch.tensor([[2, 3], [0, 0]])
    d = selection_diagnostics(q, u, member_q, candidates, chosen, delta=0.5)
    assert d["q_gap_chosen"].tolist() == pytest.approx([0.0, 1.1])
    assert d["q_gap_10"].tolist() == pytest.approx([0.9, 0.9])
    assert d["bonus_chosen"].tolist() == pytest.approx([0.0, 2.0]) and d["bonus_max"].tolist() == pytest.approx([1.0, 2.0])
    assert d["changed"].tolist() == [0.0, 1.0] and d["ucb_changes"].tolist() == [0.0, 1.0]
    assert d["member_std"].tolist() == pytest.approx([0.1, 0.1]) and d["member_std_mean"].tolist() == pytest.approx([0.1, 0.1])
    # Only candidates count: without the best pixel the gap is measured to the next one.
    candidates[0, 2, 3] = False
    d = selection_diagnostics(q, u, member_q, candidates, torch.tensor([[2, 2], [-1, -1]]), delta=0.5)
    assert d["q_gap_chosen"][0].item() == pytest.approx(0.0) and d["q_gap_10"][0].item() == pytest.approx(0.9)
    assert all(math.isnan(v[1].item()) for v in d.values())  # no grasp: nothing to report


def test_summaries_average_finite_values_and_name_the_refused_share():
    rows = [{"q_gap_10": 0.02, "bonus_chosen": 0.001, "changed": 1.0, "refused": 0.0},
            {"q_gap_10": 0.04, "bonus_chosen": float("nan"), "changed": 0.0, "refused": 1.0}]
    s = summarize_diagnostics(rows)
    assert s["decisions"] == 2 and s["q_gap_10"] == pytest.approx(0.03) and s["changed"] == pytest.approx(0.5)
    assert s["refused_share"] == pytest.approx(0.5) and "refused" not in s
    assert s["bonus_over_gap_10"] == pytest.approx(0.001 / 0.03)
    assert summarize_diagnostics([]) == {"decisions": 0}


def test_ucb_scale_std_is_the_square_root_and_a_bad_scale_is_refused():
    v = torch.tensor([0.0, 0.0004, 0.01])
    assert ucb_bonus_map(v, "variance") is v
    assert ucb_bonus_map(v, "std").tolist() == pytest.approx([0.0, 0.02, 0.1])
    with pytest.raises(ValueError, match="ucb_scale"):
        UncGraspConfig(**SMALL, ucb_scale="normal")


# ---------------------------------------------------------------- the policy reports them
def test_greedy_decisions_report_no_change_and_exploring_ones_the_bonus():
    policy = UncGraspPolicy(UncGraspConfig(**SMALL, ucb_ratio=1e6, ucb_scale="variance")).eval()  # UCB follows V alone
    batch = maps_batch()
    policy.select_action(batch, explore=False)
    greedy = diagnostics_row(policy.last_selection["diagnostics"])
    assert greedy["changed"] == 0.0 and greedy["q_gap_chosen"] == pytest.approx(0.0, abs=1e-7)
    assert greedy["ucb_changes"] == 1.0 and greedy["delta"] == 1e6  # what UCB would do on this map
    maps = policy.predict_maps(batch)
    policy.select_action(batch, explore=True)
    sel = policy.last_selection
    row = diagnostics_row(sel["diagnostics"])
    r, c = sel["pixel"][0].tolist()
    assert row["changed"] == 1.0 and row["q_gap_chosen"] > 0
    assert row["bonus_chosen"] == pytest.approx(1e6 * float(maps["v_epistemic"][0, r, c]), rel=1e-5)
    assert row["member_std"] == pytest.approx(float(maps["v_epistemic"][0, r, c].sqrt()), rel=1e-4)  # mv: std = sqrt(V_epi)
    std_policy = UncGraspPolicy(UncGraspConfig(**SMALL, ucb_ratio=1e6, ucb_scale="std")).eval()
    std_policy.load_state_dict(policy.state_dict())
    std_policy.select_action(batch, explore=True)
    std_row = diagnostics_row(std_policy.last_selection["diagnostics"])
    assert std_row["u_chosen"] == pytest.approx(float(maps["v_epistemic"].max().sqrt()), rel=1e-4)  # argmax of sqrt V


# ---------------------------------------------------------------- every action the actor can output is accepted
@pytest.mark.parametrize("exploration, explore", [("ucb", False), ("ucb", True), ("sac", True)])
def test_every_action_the_actor_can_output_is_accepted_by_the_cell(exploration, explore):
    """Saturated actors in every direction, the axis-aligned ones included: a float32 angle of exactly
    max_tilt (0.6000000238 rad) was refused by check_grasp."""
    cell = load_cell()
    policy = UncGraspPolicy(UncGraspConfig(**SMALL, exploration=exploration)).eval()
    for angle in np.linspace(-math.pi, math.pi, 17):
        with torch.no_grad():
            policy.model.actor_out.weight.zero_()  # the pre-squash mean is the bias at every pixel
            policy.model.actor_out.bias[:, 0] = 80.0 * math.cos(angle)
            policy.model.actor_out.bias[:, 1] = 80.0 * math.sin(angle)
        action = policy.select_action(maps_batch(), explore=explore)
        check_grasp(GraspCommand.from_action(action[0]), cell)  # raises GraspRefused if not


def test_squash_tilt_output_is_accepted_for_any_pre_squash_value():
    cell = load_cell()
    g = torch.Generator().manual_seed(0)
    u = torch.cat([torch.randn(2000, 1, 2, generator=g) * 10 ** torch.empty(2000, 1, 1).uniform_(-3, 3, generator=g),
                   torch.tensor([[[1e9, 0.0]], [[0.0, -1e9]], [[-1e9, 1e9]], [[0.0, 0.0]]])])
    a = squash_tilt(u, cell.max_tilt).to(torch.float32)
    for alpha, beta in a[:, 0].tolist():
        check_grasp(GraspCommand(0.5, 0.0, 0.05, alpha, beta), cell)


# ---------------------------------------------------------------- no refused grasp asked for twice
class RefusingBin:
    """A bin whose cell refuses every grasp: nothing moves, the maps stay the same."""

    def __init__(self, attempts: int):
        g = np.random.default_rng(0)
        self.last_maps = TopDownMaps(g.integers(0, 256, (H, W, 3), dtype=np.uint8),
                                     (g.random((H, W)) * 0.05).astype(np.float32), np.ones((H, W), bool))
        self.unwrapped, self.attempts, self.sent = self, attempts, []

    def reset(self, seed=None, options=None):
        self.sent = []
        return {}, {"objects_total": 3, "objects_remaining": 3}

    def step(self, action):
        self.sent.append(tuple(np.round(np.asarray(action, dtype=np.float64)[:2], 6)))
        info = {"refused": True, "refusal_reason": "test: refused", "grasp_success": False, "objects_remaining": 3}
        return {}, 0.0, False, len(self.sent) >= self.attempts, info

    def close(self):
        pass


@pytest.fixture
def checkpoint(tmp_path):
    from checkpoints import save_untrained_checkpoint

    return save_untrained_checkpoint(UncGraspConfig(**SMALL), tmp_path / "pretrained_model")


def test_the_evaluation_never_asks_for_a_refused_grasp_again_and_reports_the_diagnostics(tmp_path, checkpoint, monkeypatch):
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.eval import run

    env = RefusingBin(attempts=6)
    monkeypatch.setattr(run, "_env_for", lambda env_cfg, map_shape: env)
    m = run.evaluate(str(checkpoint), UncGraspBinEnvConfig(map_height=H, map_width=W), [5], tmp_path / "eval",
                     map_scenes=0, progress=False)
    assert len(env.sent) == 6 and len(set(env.sent)) == 6  # six refusals, six different grasps
    d = m["diagnostics"]
    assert d["decisions"] == 6 and d["refused_share"] == 1.0 and d["changed"] == 0.0  # greedy
    assert d["q_gap_10"] > 0 and d["member_std"] > 0
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["diagnostics"]["decisions"] == 6
    assert len((tmp_path / "eval" / "diagnostics.csv").read_text().splitlines()) == 7


class _Remote:
    """A method called as `actor.method.remote(...)` (with `ray.get` the identity)."""

    def __init__(self, fn):
        self.remote = fn


class FakeReplay:
    def __init__(self, grasps: int):
        self.grasps, self.added = grasps, []
        for name in ("num_attempts", "bins_done", "pending"):
            setattr(self, name, _Remote(lambda *a: 0))
        self.end_bin = _Remote(lambda actor, bins: bins + 1)
        self.may_act = _Remote(lambda actor: (len(self.added) < self.grasps, len(self.added) >= self.grasps))
        self.add = _Remote(lambda actor, seq, attempt, diagnostics=None: self.added.append((attempt, diagnostics)))


def test_an_online_actor_never_asks_for_a_refused_grasp_again_and_sends_the_diagnostics(monkeypatch):
    import ray

    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online import actor as actor_module

    env = RefusingBin(attempts=100)
    monkeypatch.setattr(actor_module, "make_grasp_env", lambda env_cfg: env)
    monkeypatch.setattr(ray, "get", lambda ref: ref)
    replay = FakeReplay(grasps=5)
    params = type("Params", (), {"pull": _Remote(lambda version: None)})()
    a = actor_module.GraspActor(0, UncGraspConfig(**SMALL), None, UncGraspBinEnvConfig(map_height=H, map_width=W),
                                replay, params, explore=True)
    a.run()
    pixels = [tuple(np.asarray(att.pixel).tolist()) for att, _ in replay.added]
    assert len(pixels) == 5 and len(set(pixels)) == 5 and len(set(env.sent)) == 5
    rows = [d for _, d in replay.added]
    assert all(r["refused"] == 1.0 and r["explore"] == 1.0 and r["delta"] == 1.0 for r in rows)
    assert all(math.isfinite(r["bonus_chosen"]) and math.isfinite(r["q_gap_10"]) for r in rows)


def test_the_replay_keeps_the_diagnostics_across_a_restart(tmp_path):
    from lerobot_uncgrasp.datasets.episodes import GraspAttempt
    from lerobot_uncgrasp.online.replay import Replay

    env = RefusingBin(attempts=1)
    r = Replay(tmp_path / "replay", (H, W), num_actors=1, num_agents=1)
    for seq in range(3):
        attempt = GraspAttempt(maps=env.last_maps, action=np.array([0.5, 0.0, 0.02, 0.0, 0.0], np.float32),
                               success=seq == 0, pixel=(seq, seq))
        r.add(0, seq, attempt, {"changed": float(seq % 2), "refused": 0.0, "q_gap_10": 0.01 * (seq + 1), "bonus_chosen": 0.001})
    r.add(0, 2, attempt, {"changed": 1.0})  # a retried call: not counted twice
    s = r.stats()["diagnostics"]
    assert s["decisions"] == 3 and s["changed"] == pytest.approx(1 / 3) and s["q_gap_10"] == pytest.approx(0.02)
    assert Replay(tmp_path / "replay", (H, W), num_actors=1, num_agents=1).stats()["diagnostics"] == s
