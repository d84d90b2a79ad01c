"""The uncgrasp policy: config checks, maps, grasp selection, losses, processors, save/load, agent exchange."""

import json
import math
import subprocess
import sys

import pytest
import torch
from small_nets import THREE_LEVEL_NET

from lerobot_uncgrasp.cell.spec import cell_dir
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.constants import (
    ACTION,
    GRASP_PIXEL,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    REWARD,
    TARGET_ACTION,
    TARGET_Q,
)
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors
from lerobot_uncgrasp.policy.nets import squash_tilt
from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS
from lerobot_uncgrasp.policy.uncertainty import mv_uncertainty, qr_uncertainty, ucb_bonus_map, ucb_delta

H, W = 24, 32  # square cells on the default 0.40 x 0.30 m workspace
SMALL = dict(map_height=H, map_width=W, device="cpu", **THREE_LEVEL_NET)
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_policy(**overrides) -> UncGraspPolicy:
    return UncGraspPolicy(UncGraspConfig(**{**SMALL, **overrides})).eval()


def random_maps(B=2, valid=None):
    g = torch.Generator().manual_seed(1)
    mask = torch.ones(B, 1, H, W) if valid is None else valid.float().reshape(B, 1, H, W)
    return {
        OBS_COLOR: torch.rand(B, 3, H, W, generator=g),
        OBS_HEIGHT: torch.rand(B, 1, H, W, generator=g) * 0.1 * mask,
        OBS_MASK: mask,
    }


def dense_batch(B=2):
    batch = random_maps(B)
    batch[TARGET_Q] = torch.rand(B, H, W)
    batch[TARGET_ACTION] = (torch.rand(B, 2, H, W) - 0.5) * 0.4
    return batch


# ---------------------------------------------------------------- config


def test_config_defaults_match_the_cell_and_describe_features():
    cfg = UncGraspConfig(device="cpu")
    cell = json.loads((cell_dir() / "cell.json").read_text())
    assert cfg.grid == WorkspaceGrid(**cell["workspace"])
    assert cfg.max_tilt == cell["max_tilt"]
    assert (cfg.critic, cfg.ensemble_size, cfg.num_quantiles, cfg.ucb_ratio) == ("mv", 3, 10, 1.0)
    assert cfg.actor_lr == cfg.critic_lr == 1e-3  # not the paper's 1e-4: docs/results/offline_fit/report.md
    assert {k: tuple(f.shape) for k, f in cfg.input_features.items()} == {
        OBS_COLOR: (3, 96, 128), OBS_HEIGHT: (1, 96, 128), OBS_MASK: (1, 96, 128)
    }
    assert tuple(cfg.output_features[ACTION].shape) == (5,)
    assert cfg.type == "uncgrasp"


@pytest.mark.parametrize(
    "overrides, message",
    [
        (dict(critic="gauss"), "critic must be one of"),
        (dict(exploration="eps"), "exploration must be one of"),
        (dict(uncertainty="both"), "uncertainty must be one of"),
        (dict(ucb_schedule="linear"), "ucb_schedule must be one of"),
        (dict(critic="qr", num_quantiles=1), "num_quantiles >= 2"),
        (dict(map_height=24, map_width=24), "square"),
        (dict(ensemble_size=0), "ensemble_size"),
        (dict(ucb_schedule="cosine", ucb_schedule_steps=0), "ucb_schedule_steps"),
        (dict(log_std_min=1.0, log_std_max=0.0), "log_std_min"),
        (dict(bootstrap="jackknife"), "bootstrap must be one of"),
        (dict(nll_beta=1.5), "nll_beta"),
        (dict(lr_schedule="step"), "lr_schedule must be one of"),
    ],
)
def test_contradicting_config_fields_raise(overrides, message):
    with pytest.raises(ValueError, match=message):
        UncGraspConfig(**{**SMALL, **overrides})


def test_cosine_lr_schedule_anneals_every_group_to_zero_over_the_run():
    """`lr_schedule="cosine"` is the training preset lerobot-train builds; the default keeps the rates constant."""
    assert UncGraspConfig(**SMALL).get_scheduler_preset() is None
    cfg = UncGraspConfig(**{**SMALL, "lr_schedule": "cosine", "critic_lr": 1e-3, "actor_lr": 5e-4})
    policy = UncGraspPolicy(cfg)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    scheduler = cfg.get_scheduler_preset().build(optimizer, num_training_steps=10)
    start = [g["lr"] for g in optimizer.param_groups]
    lrs = []
    for _ in range(10):
        optimizer.step()
        scheduler.step()
        lrs.append([g["lr"] for g in optimizer.param_groups])
    assert max(start) == pytest.approx(1e-3) and min(start) < 1e-3  # per-group rates, each annealed
    assert [r / s for r, s in zip(lrs[4], start, strict=True)] == pytest.approx([0.5] * len(start))
    assert lrs[-1] == pytest.approx([0.0] * len(start), abs=1e-12)


def test_dataset_features_keep_only_the_map_keys_and_adopt_the_map_size():
    cfg = UncGraspConfig(device="cpu")
    features = {
        OBS_COLOR: {"dtype": "image", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
        OBS_HEIGHT: {"dtype": "float32", "shape": (1, H, W), "names": None},
        OBS_MASK: {"dtype": "float32", "shape": (H, W), "names": None},
        "observation.images.camera_color": {"dtype": "image", "shape": (48, 64, 3), "names": ["height", "width", "channels"]},
        "observation.camera_depth": {"dtype": "float32", "shape": (48, 64), "names": None},
        TARGET_Q: {"dtype": "float32", "shape": (H, W), "names": None},
        ACTION: {"dtype": "float32", "shape": (5,), "names": None},
    }
    cfg.set_dataset_feature_metadata(features)
    assert (cfg.map_height, cfg.map_width) == (H, W)
    assert sorted(cfg.input_features) == sorted([OBS_COLOR, OBS_HEIGHT, OBS_MASK])
    assert tuple(cfg.input_features[OBS_COLOR].shape) == (3, H, W)
    del features[OBS_MASK]
    with pytest.raises(ValueError, match="observation.valid_mask"):
        UncGraspConfig(device="cpu").set_dataset_feature_metadata(features)


def test_mismatched_input_features_are_a_clear_error():
    cfg = UncGraspConfig(**SMALL)
    cfg.input_features = UncGraspConfig(device="cpu").input_features  # 96x128 features, 24x32 map
    with pytest.raises(ValueError, match="map_height"):
        UncGraspPolicy(cfg)


# ---------------------------------------------------------------- maps


@pytest.mark.parametrize("critic", ["mv", "qr"])
def test_predict_maps_shapes_and_formulas(critic):
    policy = make_policy(critic=critic, num_quantiles=4)
    with torch.no_grad():
        maps = policy.predict_maps(random_maps(B=2))
    N = policy.config.ensemble_size
    for key in ("q", "v_epistemic", "v_aleatoric", "v_total", "q_ucb"):
        assert maps[key].shape == (2, H, W), key
    assert maps["action_map"].shape == (2, 2, H, W)
    assert maps["member_q"].shape == (2, N, H, W)
    if critic == "mv":
        assert maps["member_var"].shape == (2, N, H, W)
        expected = mv_uncertainty(maps["member_q"], maps["member_var"])
    else:
        assert maps["member_quantiles"].shape == (2, N, 4, H, W)
        assert "member_var" not in maps
        expected = qr_uncertainty(maps["member_quantiles"])
    for key, value in expected.items():
        torch.testing.assert_close(maps[key], value)
    torch.testing.assert_close(maps["q_ucb"], maps["q"] + policy.ucb_delta * ucb_bonus_map(maps["v_epistemic"], policy.config.ucb_scale))
    assert maps["action_map"].abs().max() <= policy.config.max_tilt
    # Agents start from different initialisations, so they disagree.
    assert maps["v_epistemic"].mean() > 0


def test_default_policy_acts_on_a_batch_built_from_its_features():
    cfg = UncGraspConfig(device="cpu")
    policy = UncGraspPolicy(cfg).eval()
    batch = {k: torch.rand(1, *f.shape) for k, f in cfg.input_features.items()}
    batch[OBS_MASK] = torch.ones_like(batch[OBS_MASK])
    action = policy.select_action(batch)
    assert action.shape == (1, 5) and torch.isfinite(action).all()


# ---------------------------------------------------------------- selection


@pytest.mark.parametrize("mode", ["greedy", "ucb", "sac"])
def test_masked_pixels_are_never_chosen(mode):
    policy = make_policy(exploration="sac" if mode == "sac" else "ucb")
    g = torch.Generator().manual_seed(3)
    for _ in range(5):
        valid = torch.rand(4, H, W, generator=g) < 0.05
        valid[:, 0, 0] = True  # at least one valid pixel each
        batch = random_maps(B=4, valid=valid)
        action = policy.select_action(batch, explore=mode != "greedy")
        sel = policy.last_selection
        rows, cols = sel["pixel"].unbind(1)
        assert valid[torch.arange(4), rows, cols].all()
        assert not sel["no_grasp"].any()
        x, y = policy.grid.pixel_to_xy(rows.float(), cols.float())
        torch.testing.assert_close(action[:, 0], x)
        torch.testing.assert_close(action[:, 1], y)
        torch.testing.assert_close(action[:, 2], policy.grid.floor_z + batch[OBS_HEIGHT][torch.arange(4), 0, rows, cols])
        assert (action[:, 3:].abs() <= policy.config.max_tilt).all()


def test_greedy_and_ucb_pick_the_argmax_of_their_maps():
    policy = make_policy(exploration="ucb", uncertainty="epistemic", ucb_ratio=50.0)
    batch = random_maps(B=3)
    with torch.no_grad():
        maps = policy.predict_maps(batch)
    policy.select_action(batch, explore=False)
    greedy = policy.last_selection
    assert greedy["delta"] == 0.0
    assert (greedy["pixel"][:, 0] * W + greedy["pixel"][:, 1] == maps["q"].reshape(3, -1).argmax(1)).all()
    torch.testing.assert_close(greedy["q"], maps["q"].reshape(3, -1).max(1).values)
    policy.explore = True  # the attribute drives select_action when explore=None
    policy.select_action(batch)
    sel = policy.last_selection
    assert sel["delta"] == 50.0
    assert (sel["pixel"][:, 0] * W + sel["pixel"][:, 1] == maps["q_ucb"].reshape(3, -1).argmax(1)).all()
    flat = sel["pixel"][:, 0] * W + sel["pixel"][:, 1]
    torch.testing.assert_close(sel["uncertainty"], maps["v_epistemic"].reshape(3, -1).gather(1, flat[:, None])[:, 0])


def test_pick_erosion_ranks_a_pixel_by_its_worst_neighbour():
    from lerobot_uncgrasp.policy.modeling_uncgrasp import eroded_score

    score = torch.zeros(1, 6, 8)
    score[0, 1:4, 1:4] = 0.8  # a plateau, 3 x 3
    score[0, 2, 6] = 1.0  # a lone peak at the edge of the map
    valid = torch.ones(1, 6, 8, dtype=torch.bool)
    assert int(score.flatten().argmax()) == 2 * 8 + 6
    eroded = eroded_score(score, valid, 1)
    assert eroded[0, 2, 2] == pytest.approx(0.8) and eroded[0, 2, 6] == 0.0
    assert int(eroded.flatten().argmax()) == 2 * 8 + 2  # the plateau's centre
    valid[0, 1, 1] = False  # an invalid cell counts as the map's lowest valid score
    assert eroded_score(score, valid, 1)[0, 2, 2] == 0.0

    policy = make_policy(pick_erosion=2)
    batch = random_maps(B=2)
    with torch.no_grad():
        maps = policy.predict_maps(batch)
    policy.select_action(batch, explore=False)
    expected = eroded_score(maps["q"], batch[OBS_MASK][:, 0] > 0.5, 2).reshape(2, -1).argmax(1)
    pixel = policy.last_selection["pixel"]
    assert (pixel[:, 0] * W + pixel[:, 1] == expected).all()
    with pytest.raises(ValueError, match="pick_erosion"):
        UncGraspConfig(**SMALL, pick_erosion=-1)


def test_greedy_rotations_average_q_over_quarter_turns_turned_back_and_leave_explorers_alone():
    batch = random_maps(B=2)
    plain = make_policy()
    turned = {k: torch.rot90(v, 2, dims=(-2, -1)) for k, v in batch.items()}
    torch.testing.assert_close(plain.greedy_q(batch), plain.predict_maps(batch)["q"])
    for rotations in (2, 4):
        tta = make_policy(greedy_rotations=rotations)
        tta.load_state_dict(plain.state_dict())
        q = tta.greedy_q(batch)
        assert not torch.allclose(q, plain.predict_maps(batch)["q"])  # the turned views see the scene differently
        # averaged over a group of turns, the map turns with the scene: half a turn in gives half a turn out
        torch.testing.assert_close(tta.greedy_q(turned), torch.rot90(q, 2, dims=(-2, -1)), atol=1e-5, rtol=1e-4)
        tta.reset()
        tta.select_action(batch, explore=False)
        pixel = tta.last_selection["pixel"]
        assert (pixel[:, 0] * W + pixel[:, 1] == q.reshape(2, -1).argmax(1)).all()
        tta.reset(), plain.reset()
        tta.select_action(batch, explore=True), plain.select_action(batch, explore=True)
        assert torch.equal(tta.last_selection["pixel"], plain.last_selection["pixel"])
    for bad in (0, 3, 8):
        with pytest.raises(ValueError, match="greedy_rotations"):
            UncGraspConfig(**SMALL, greedy_rotations=bad)


def test_greedy_lcb_ranks_a_greedy_pick_by_q_minus_the_agents_spread_and_never_an_explorers():
    batch = random_maps(B=3)
    plain, lcb = make_policy(), make_policy(greedy_lcb_ratio=2.0)
    lcb.load_state_dict(plain.state_dict())
    with torch.no_grad():
        maps = plain.predict_maps(batch)
    sigma = maps["v_epistemic"].sqrt()
    assert float(sigma.std()) > 0  # the random agents disagree unevenly, so the ranking can change

    def flat_pick(policy, explore):
        policy.reset()
        policy.select_action(batch, explore=explore)
        pixel = policy.last_selection["pixel"]
        return pixel[:, 0] * W + pixel[:, 1]

    expected = (maps["q"] - 2.0 * sigma).reshape(3, -1).argmax(1)
    assert (expected != maps["q"].reshape(3, -1).argmax(1)).any()  # the penalty changes some pick here
    assert (flat_pick(lcb, False) == expected).all()
    assert (flat_pick(plain, False) == maps["q"].reshape(3, -1).argmax(1)).all()
    assert (flat_pick(lcb, True) == flat_pick(plain, True)).all()  # an explorer adds the bonus, never the penalty
    flat_pick(lcb, False)  # the executed grasp reports its Q, not its lower bound
    torch.testing.assert_close(lcb.last_selection["q"], maps["q"].reshape(3, -1).gather(1, expected[:, None])[:, 0])
    for bad in (-0.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="greedy_lcb_ratio"):
            UncGraspConfig(**SMALL, greedy_lcb_ratio=bad)


def test_pick_centring_moves_a_greedy_pick_to_its_face_middle_and_reads_the_grasp_there():
    from lerobot_uncgrasp.perception import surface_centred_pixels

    batch = random_maps(B=2)
    # Strips 5 cells wide, 50 mm apart in height: a pick anywhere but a strip's middle column has its middle elsewhere.
    batch[OBS_HEIGHT] = (0.05 * ((torch.arange(W) // 5) % 2)).expand(2, 1, H, W).clone()
    plain, centring = make_policy(), make_policy(pick_centring_radius=0.05)
    centring.load_state_dict(plain.state_dict())
    with torch.no_grad():
        maps = plain.predict_maps(batch)
    plain.select_action(batch, explore=False)
    argmax = plain.last_selection["pixel"]
    action = centring.select_action(batch, explore=False)
    pixel = centring.last_selection["pixel"]
    radius = 0.05 / centring.grid.cell_size
    expected = surface_centred_pixels(batch[OBS_HEIGHT][:, 0], batch[OBS_MASK][:, 0] > 0.5, argmax, radius, 0.008)
    assert torch.equal(pixel, expected) and (pixel != argmax).any(dim=1).all()  # each pick moved
    assert torch.equal(centring.last_selection["ranked_pixel"], argmax)
    b, r, c = torch.arange(2), pixel[:, 0], pixel[:, 1]
    x, y = centring.grid.pixel_to_xy(r.float(), c.float())
    torch.testing.assert_close(action[:, :2], torch.stack([x, y], dim=1))
    torch.testing.assert_close(action[:, 2], centring.grid.floor_z + batch[OBS_HEIGHT][b, 0, r, c])
    torch.testing.assert_close(action[:, 3:], maps["action_map"][b, :, r, c])  # the tilt of the moved cell
    torch.testing.assert_close(centring.last_selection["q"], maps["q"][b, r, c])
    keeping = make_policy(pick_centring_radius=0.05, pick_centring_tilt="ranked")
    keeping.load_state_dict(plain.state_dict())
    kept = keeping.select_action(batch, explore=False)
    ranked_tilt = maps["action_map"][b, :, argmax[:, 0], argmax[:, 1]]
    torch.testing.assert_close(kept[:, :3], action[:, :3])  # the same moved cell
    torch.testing.assert_close(kept[:, 3:], ranked_tilt)
    assert not torch.allclose(kept[:, 3:], action[:, 3:])
    # "critic": of the two tilts, the one the ensemble rates higher at the moved cell, judged here through the
    # critic's per-pixel path on the gathered embedding (the policy evaluates the whole map).
    with torch.no_grad():
        critic_emb = plain.model.encode(plain._inputs(batch)[1])[1]
        q_ranked = plain.model.critic_q_at(critic_emb, pixel, ranked_tilt).mean(dim=1)
        q_moved = plain.model.critic_q_at(critic_emb, pixel, action[:, 3:]).mean(dim=1)
    judging = make_policy(pick_centring_radius=0.05, pick_centring_tilt="critic")
    judging.load_state_dict(plain.state_dict())
    judged = judging.select_action(batch, explore=False)
    torch.testing.assert_close(judged[:, :3], action[:, :3])
    torch.testing.assert_close(judged[:, 3:], torch.where((q_ranked > q_moved)[:, None], ranked_tilt, action[:, 3:]))
    torch.testing.assert_close(judging.last_selection["q"], torch.maximum(q_ranked, q_moved))
    with pytest.raises(ValueError, match="pick_centring_tilt"):
        UncGraspConfig(**SMALL, pick_centring_tilt="normal")
    centring.reset(), plain.reset()
    centring.select_action(batch, explore=True), plain.select_action(batch, explore=True)
    assert torch.equal(centring.last_selection["pixel"], plain.last_selection["pixel"])  # explorers pick as they learned
    centring.config.pick_centring_when_exploring = True
    centring.reset(), plain.reset()
    centring.select_action(batch, explore=True), plain.select_action(batch, explore=True)
    explored = plain.last_selection["pixel"]
    assert torch.equal(centring.last_selection["ranked_pixel"], explored)
    assert torch.equal(centring.last_selection["pixel"], surface_centred_pixels(
        batch[OBS_HEIGHT][:, 0], batch[OBS_MASK][:, 0] > 0.5, explored, radius, 0.008))
    assert (centring.last_selection["pixel"] != explored).any()
    for bad in (dict(pick_centring_radius=-0.01), dict(pick_centring_radius=float("nan")), dict(pick_centring_max_step=0.0)):
        with pytest.raises(ValueError, match="pick_centring"):
            UncGraspConfig(**SMALL, **bad)


def test_sac_exploration_samples_and_greedy_is_deterministic():
    policy = make_policy(exploration="sac")
    batch = random_maps(B=2)
    greedy = []
    for _ in range(2):
        policy.reset()  # the same episode state: no failed grasp remembered
        greedy.append(policy.select_action(batch, explore=False))
    assert torch.equal(greedy[0], greedy[1])
    explored = []
    for _ in range(2):
        policy.reset()
        explored.append(policy.select_action(batch, explore=True))
    assert not torch.equal(explored[0][:, 3:], explored[1][:, 3:])
    assert policy.last_selection["delta"] == 0.0 and torch.isfinite(policy.last_selection["q"]).all()


def test_cosine_schedule_follows_the_online_step():
    policy = make_policy(exploration="ucb", ucb_schedule="cosine", ucb_schedule_steps=100, ucb_ratio=1.0)
    batch = random_maps(B=1)
    deltas = []
    for step in (0, 50, 100, 200):
        policy.set_online_step(step)
        policy.select_action(batch, explore=True)
        deltas.append(policy.last_selection["delta"])
    assert deltas == pytest.approx([ucb_delta("cosine", 1.0, s, 100) for s in (0, 50, 100, 200)])
    assert deltas[0] == pytest.approx(1.0) and deltas[2] == pytest.approx(0.0, abs=1e-12)


def test_nan_and_all_invalid_depth_give_no_grasp_not_a_crash():
    policy = make_policy()
    batch = random_maps(B=3)
    batch[OBS_HEIGHT][0] = torch.nan  # sample 0: no depth at all (mask still says 1)
    batch[OBS_MASK][1] = 0.0  # sample 1: everything masked
    batch[OBS_HEIGHT][2, 0, :, : W // 2] = torch.inf  # sample 2: half the map without depth
    pre, _ = make_uncgrasp_pre_post_processors(policy.config)  # the one place the maps are cleaned
    action = policy.select_action(pre(batch))
    sel = policy.last_selection
    assert sel["no_grasp"].tolist() == [True, True, False]
    assert torch.isnan(action[:2]).all() and torch.isfinite(action[2]).all()
    assert sel["pixel"][2, 1] >= W // 2
    assert (sel["pixel"][:2] == -1).all() and torch.isnan(sel["q"][:2]).all()


def test_bad_input_shapes_name_the_problem():
    policy = make_policy()
    batch = random_maps(B=1)
    with pytest.raises(ValueError, match=OBS_COLOR):
        policy.select_action({**batch, OBS_COLOR: torch.rand(1, 4, H, W)})
    with pytest.raises(ValueError, match=OBS_HEIGHT):
        policy.select_action({**batch, OBS_HEIGHT: torch.rand(1, 1, H + 1, W)})
    with pytest.raises(ValueError, match=OBS_MASK):
        policy.select_action({OBS_COLOR: batch[OBS_COLOR], OBS_HEIGHT: batch[OBS_HEIGHT]})
    with pytest.raises(ValueError, match="dense targets"):
        policy.forward(batch)


# ---------------------------------------------------------------- losses and training API


@pytest.mark.parametrize("critic", ["mv", "qr"])
@pytest.mark.parametrize("exploration", ["ucb", "sac"])
def test_forward_on_dense_targets_and_transitions(critic, exploration):
    policy = make_policy(critic=critic, exploration=exploration, num_quantiles=3, learn_temperature=exploration == "sac").train()
    batch = dense_batch(B=2)
    batch[GRASP_PIXEL] = torch.tensor([[3, 4], [10, 20]])
    batch[ACTION] = torch.tensor([[0.4, 0.0, 0.02, 0.1, -0.1], [0.5, 0.05, 0.0, 0.0, 0.2]])
    batch[REWARD] = torch.tensor([[1.0], [0.0]])
    loss, logs = policy.forward(batch)
    assert loss.ndim == 0 and torch.isfinite(loss)
    assert {"critic_dense_loss", "critic_grasp_loss", "actor_loss", "bc_loss", "loss"} <= set(logs)
    assert all(isinstance(v, float) for v in logs.values())
    loss.backward()
    for name, p in policy.named_parameters():
        if p.requires_grad:
            assert p.grad is not None and torch.isfinite(p.grad).all(), name
    per_sample, _ = policy.forward(batch, reduction="none")
    assert per_sample.shape == (2,)


def test_dense_targets_count_where_the_depth_is_valid_and_finite_and_an_old_target_mask_is_ignored():
    """The labels cover every valid cell, so the dense losses read no target mask: a target under
    invalid depth or a NaN target changes nothing, and the "target.mask" plane that datasets made
    before 2026-12-18 carry is ignored."""
    valid = torch.ones(2, H, W, dtype=torch.bool)
    valid[:, :, :5] = False
    batch = {**random_maps(B=2, valid=valid), TARGET_Q: torch.rand(2, H, W), TARGET_ACTION: torch.zeros(2, 2, H, W)}
    policy = make_policy(dense_crop=None, augmentation=False).train()

    def dense_loss(b):
        torch.manual_seed(0)
        return policy.forward(b)[1]["critic_dense_loss"]

    under_invalid_depth = {**batch, TARGET_Q: torch.where(valid, batch[TARGET_Q], 5.0)}
    assert dense_loss(under_invalid_depth) == pytest.approx(dense_loss(batch))
    one_nan = {**batch, TARGET_Q: batch[TARGET_Q].clone()}
    one_nan[TARGET_Q][:, 3, 10] = float("nan")
    assert math.isfinite(dense_loss(one_nan)) and dense_loss(one_nan) != pytest.approx(dense_loss(batch))
    assert dense_loss({**batch, "target.mask": torch.zeros(2, H, W)}) == dense_loss(batch)


@pytest.mark.parametrize("beta", [0.0, 0.5, 1.0])
def test_beta_nll_weights_the_mean_gradient_by_the_variance(beta):
    """d loss / d q = (q - target) * var**(beta - 1): plain NLL (beta 0) divides by the variance, so a
    high-variance pixel stalls; beta 1 is a squared error's gradient whatever the variance."""
    policy = make_policy(nll_beta=beta)
    q = torch.tensor([[0.2, 0.2]], requires_grad=True)
    raw_var = torch.tensor([[-2.0, 1.0]], requires_grad=True)  # a low and a high variance
    out = torch.stack([q, raw_var], dim=2)[..., None]  # (B=1, N=2, O=2, 1)
    target = torch.ones(1, 1, 1)
    policy._critic_pixel_loss(out, target).sum().backward()
    var = policy._variance(out.detach())[0, :, 0]
    expected = (0.2 - 1.0) * var ** (beta - 1.0)
    assert torch.allclose(q.grad[0], expected, rtol=1e-5), (q.grad, expected)


def test_no_grasp_transitions_are_left_out_and_bad_pixels_rejected():
    policy = make_policy().train()
    batch = random_maps(B=2)
    batch[ACTION] = torch.tensor([[0.4, 0.0, 0.02, 0.1, -0.1], [float("nan")] * 5])
    batch[REWARD] = torch.tensor([[1.0], [0.0]])
    batch[GRASP_PIXEL] = torch.tensor([[3, 4], [-1, -1]])  # sample 1: select_action found no grasp
    batch[BOOTSTRAP_WEIGHTS] = torch.ones(2, 3)
    loss, logs = policy.forward(batch)
    assert torch.isfinite(loss)
    only_first = {k: v[:1] for k, v in batch.items()}
    _, logs_first = policy.forward(only_first)
    assert logs["critic_grasp_loss"] == pytest.approx(logs_first["critic_grasp_loss"], rel=1e-5)
    batch[GRASP_PIXEL] = torch.tensor([[3, 4], [0, W]])
    with pytest.raises(ValueError, match="outside"):
        policy.forward(batch)


@pytest.mark.parametrize("exploration", ["ucb", "sac"])
def test_online_actor_loss_reaches_the_action_map_only_at_the_executed_pixel(exploration):
    """The paper's online objective: on grasp transitions the actor, like the critic, is trained
    at the selected pixel only (on dense data at every valid pixel). Checked on the full-map path,
    whose action maps exist everywhere (the local path equals it: tests/test_crops.py)."""
    policy = make_policy(exploration=exploration, local_transition_loss=False).train()
    captured = {}
    actor = policy.model.actor

    def keep_actor_maps(emb):
        mean, raw_log_std = actor(emb)
        mean.retain_grad()
        captured["mean"] = mean
        return mean, raw_log_std

    policy.model.actor = keep_actor_maps
    batch = random_maps(B=2)
    batch[ACTION] = torch.tensor([[0.4, 0.0, 0.02, 0.1, -0.1], [0.5, 0.05, 0.0, 0.0, 0.2]])
    batch[REWARD] = torch.tensor([[1.0], [0.0]])
    batch[GRASP_PIXEL] = torch.tensor([[3, 4], [10, 20]])
    loss, _ = policy.forward(batch)
    loss.backward()
    touched = captured["mean"].grad.abs().sum(dim=(1, 2)) > 0  # (B, H, W)
    assert touched.sum() == 2 and touched[0, 3, 4] and touched[1, 10, 20]
    dense = dense_batch(B=2)
    policy.forward(dense)[0].backward()
    assert (captured["mean"].grad.abs().sum(dim=(1, 2)) > 0).float().mean() > 0.5  # most pixels (ReLU zeros aside)


def test_transition_critic_is_the_critic_map_at_the_executed_pixel():
    policy = make_policy(critic="qr", num_quantiles=3)
    _, x = policy._inputs(random_maps(B=2))
    _, critic_emb = policy.model.encode(x)
    executed = torch.tensor([[0.2, -0.1], [0.0, 0.3]])
    pixels = torch.tensor([[5, 7], [20, 31]])
    at = policy.model.critic_at(critic_emb, pixels, executed)
    filled = executed[:, None, :, None, None].expand(2, 1, 2, H, W)
    full = policy.model.critic(policy.model.critic_state_features(critic_emb), filled)
    torch.testing.assert_close(at, full[torch.arange(2), :, :, pixels[:, 0], pixels[:, 1]])


def test_bootstrap_weights_give_each_agent_its_own_data():
    policy = make_policy().train()
    batch = dense_batch(B=2)
    batch[BOOTSTRAP_WEIGHTS] = torch.tensor([[1.0, 0.0, 2.0], [1.0, 0.0, 0.0]])
    loss, _ = policy.forward(batch)
    loss.backward()
    stem = policy.model.critic_trunk.stem.weight.grad
    assert stem[0].abs().sum() > 0 and stem[2].abs().sum() > 0
    assert stem[1].abs().sum() == 0  # agent 1 saw no sample
    actor_stem = policy.model.actor_trunk.stem.weight.grad
    assert actor_stem[1].abs().sum() == 0 and actor_stem[0].abs().sum() > 0


def test_actor_loss_does_not_train_the_critic():
    policy = make_policy(bc_weight=0.0).train()
    batch = random_maps(B=2)
    batch[GRASP_PIXEL] = torch.tensor([[1, 1], [2, 2]])
    batch[ACTION] = torch.zeros(2, 5)
    batch[REWARD] = torch.ones(2, 1)
    # The actor term exactly as forward() builds it: the critic's features and weights are detached.
    _, x = policy._inputs(batch)
    actor_emb, critic_emb = policy.model.encode(x)
    mean, _ = policy._actor_maps(actor_emb)
    sf = policy.model.critic_state_features(critic_emb)
    q = policy._critic_q(policy.model.critic(sf.detach(), squash_tilt(mean, policy.config.max_tilt), detach_weights=True))
    (-q.mean()).backward()
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in policy.model.critic_parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in policy.model.actor_parameters())


def test_optim_params_split_actor_and_critic_with_their_learning_rates():
    policy = make_policy(actor_lr=3e-4, critic_lr=2e-4, learn_temperature=True, exploration="sac")
    groups = policy.get_optim_params()
    assert [g["lr"] for g in groups] == [3e-4, 2e-4, policy.config.temperature_lr]
    ids = [id(p) for g in groups for p in g["params"]]
    assert len(ids) == len(set(ids))
    assert set(ids) == {id(p) for p in policy.parameters() if p.requires_grad}
    optimizer = policy.config.get_optimizer_preset().build(groups)
    assert [g["lr"] for g in optimizer.param_groups] == [3e-4, 2e-4, policy.config.temperature_lr]


def test_agent_weights_exchange_exactly_between_ensemble_sizes():
    ensemble = make_policy(ensemble_size=3)
    single = make_policy(ensemble_size=1)
    state = ensemble.agent_state_dict(1)
    single.load_agent_state_dict(0, state)
    for name, value in single.agent_state_dict(0).items():
        assert torch.equal(value, state[name]), name
    _, x = ensemble._inputs(random_maps(B=1))
    actor_e, critic_e = ensemble.model.encode(x)
    actor_s, critic_s = single.model.encode(x)
    mean_e, log_std_e = ensemble._actor_maps(actor_e)
    mean_s, log_std_s = single._actor_maps(actor_s)
    torch.testing.assert_close(mean_e[:, 1:2], mean_s)
    torch.testing.assert_close(log_std_e[:, 1:2], log_std_s)
    action = torch.rand(1, 1, 2, H, W) * 0.2
    out_e = ensemble.model.critic(ensemble.model.critic_state_features(critic_e), action)
    out_s = single.model.critic(single.model.critic_state_features(critic_s), action)
    torch.testing.assert_close(out_e[:, 1:2], out_s)
    # ... and back into another slot.
    ensemble.load_agent_state_dict(2, single.agent_state_dict(0))
    assert torch.equal(ensemble.model.critic_trunk.stem.weight[2], ensemble.model.critic_trunk.stem.weight[1])
    with pytest.raises(IndexError):
        single.agent_state_dict(1)
    with pytest.raises(ValueError, match="shape"):
        make_policy(ensemble_size=1, head_hidden=8).load_agent_state_dict(0, state)


# ---------------------------------------------------------------- processors, save / load


def test_preprocessor_batches_cleans_and_keeps_supervision_keys():
    cfg = UncGraspConfig(**SMALL)
    pre, post = make_uncgrasp_pre_post_processors(cfg)
    height = torch.rand(H, W) * 0.1
    height[0, :5] = torch.nan
    obs = {OBS_COLOR: torch.rand(3, H, W), OBS_HEIGHT: height, OBS_MASK: torch.ones(1, H, W), TARGET_Q: torch.rand(H, W)}
    out = pre(obs)
    assert out[OBS_COLOR].shape == (1, 3, H, W)
    assert out[OBS_HEIGHT].shape == out[OBS_MASK].shape == (1, 1, H, W)
    assert out[OBS_MASK][0, 0, 0, :5].sum() == 0 and out[OBS_MASK][0, 0, 1].all()
    assert torch.isfinite(out[OBS_HEIGHT]).all()
    assert TARGET_Q in out  # LeRobot's converters would drop it without the plugin's fix
    action = post(make_policy().select_action(out))
    assert action.shape == (1, 5)
    with pytest.raises(ValueError, match=OBS_HEIGHT):
        pre({**obs, OBS_HEIGHT: torch.rand(2, 3, H, W)})


def test_save_load_round_trip_gives_identical_outputs(tmp_path):
    policy = make_policy(critic="qr", num_quantiles=3)
    cfg = policy.config
    pre, post = make_uncgrasp_pre_post_processors(cfg)
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    loaded = UncGraspPolicy.from_pretrained(tmp_path)
    assert loaded.config.critic == "qr" and loaded.config.num_quantiles == 3
    from lerobot.policies.factory import make_pre_post_processors

    pre2, _ = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path))
    batch = pre2(random_maps(B=2))
    with torch.no_grad():
        a, b = policy.predict_maps(batch), loaded.predict_maps(batch)
    for key in a:
        assert torch.equal(a[key], b[key]), key
    assert torch.equal(policy.select_action(batch), loaded.select_action(batch))


def test_plugin_discovery_in_a_fresh_process():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "from lerobot.policies.factory import make_policy_config, get_policy_class\n"
        "cfg = make_policy_config('uncgrasp', device='cpu', critic='qr')\n"
        "cls = get_policy_class('uncgrasp')\n"
        "print(type(cfg).__name__, cls.__name__, cfg.critic)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().splitlines()[-1] == "UncGraspConfig UncGraspPolicy qr"


def _transition_maps(B=4):
    batch = random_maps(B)
    batch[ACTION] = torch.cat([torch.zeros(B, 3), 0.3 * torch.rand(B, 2, generator=torch.Generator().manual_seed(2)) - 0.15], 1)
    batch[REWARD] = torch.tensor([[1.0], [0.0]] * (B // 2))
    batch[GRASP_PIXEL] = torch.tensor([[3, 4], [10, 20], [0, 31], [23, 0]][:B])
    return batch


@pytest.mark.parametrize("critic", ["mv", "qr"])
@pytest.mark.parametrize("data", ["dense", "transitions"])
def test_a_bf16_autocast_step_has_the_float32_loss_and_gradients_within_bf16_rounding(critic, data):
    """The numerics check of `--accelerator.mixed_precision=bf16` / `--mixed_precision=bf16`: the same
    step under CPU bf16 autocast gives the float32 loss and gradients to bf16's rounding (8 bits of
    mantissa), not some other objective; weights and gradients stay float32."""
    policy = make_policy(critic=critic, num_quantiles=5).train()
    batch = dense_batch(B=2) if data == "dense" else _transition_maps()
    results = {}
    for amp in (False, True):
        policy.zero_grad()
        torch.manual_seed(0)  # the same augmentation and dense crop in both
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp):
            loss, _ = policy.forward(dict(batch))
        loss.backward()
        grads = torch.cat([p.grad.flatten() for p in policy.parameters() if p.grad is not None])
        assert loss.dtype == grads.dtype == torch.float32
        results[amp] = (float(loss.detach()), grads)
    (loss32, grad32), (loss16, grad16) = results[False], results[True]
    assert loss16 == pytest.approx(loss32, rel=2e-2, abs=2e-3)
    assert torch.nn.functional.cosine_similarity(grad16, grad32, dim=0) > 0.999
    assert (grad16 - grad32).norm() < 0.05 * grad32.norm()
    assert not torch.equal(grad16, grad32)  # it did run in bf16
