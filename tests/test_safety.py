"""What must never reach the arm: grasps at pixels without depth or with non-finite scores, grasps off
the observed surface, tilts the cell refuses, a refused grasp asked for again, corrupt weights."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file
from small_nets import TWO_LEVEL_NET

from lerobot_uncgrasp.cell.grasp import GraspCommand, GraspRefused, check_against_height_map, check_grasp
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.cell.workspace import tilt_of
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.hub.verify import CheckpointError
from lerobot_uncgrasp.perception import TopDownMaps
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy
from lerobot_uncgrasp.policy.nets import squash_tilt

H, W = 24, 32
SMALL = dict(map_height=H, map_width=W, device="cpu", **TWO_LEVEL_NET)
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_policy(**overrides) -> UncGraspPolicy:
    return UncGraspPolicy(UncGraspConfig(**{**SMALL, **overrides})).eval()


def maps_batch(valid: torch.Tensor | None = None, B: int = 1) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(3)
    mask = torch.ones(B, 1, H, W) if valid is None else valid.float().reshape(B, 1, H, W)
    return {OBS_COLOR: torch.rand(B, 3, H, W, generator=g), OBS_HEIGHT: torch.rand(B, 1, H, W, generator=g) * 0.05 * mask,
            OBS_MASK: mask}


def poison(policy: UncGraspPolicy, layer: str = "critic_out") -> None:
    with torch.no_grad():
        getattr(policy.model, layer).bias.fill_(float("nan"))


# ---------------------------------------------------------------- the policy's selection
@pytest.mark.parametrize("explore, exploration", [(False, "ucb"), (True, "ucb"), (True, "sac")])
def test_nan_scores_never_command_a_grasp_at_a_pixel_without_depth(explore, exploration):
    """The reported bug: NaN at every valid pixel made an invalid pixel (mask -inf turned into
    -3.4e38 by nan_to_num) win, with z at the floor and no_grasp False."""
    policy = make_policy(exploration=exploration)
    poison(policy)
    valid = torch.zeros(1, H, W, dtype=torch.bool)
    valid[0, 5:9, 10:14] = True
    action = policy.select_action(maps_batch(valid), explore=explore)
    sel = policy.last_selection
    assert bool(sel["no_grasp"][0]) and torch.isnan(action).all() and sel["pixel"][0].tolist() == [-1, -1]
    assert "not finite" in sel["reason"][0] and "16 valid pixels" in sel["reason"][0]


def test_a_non_finite_action_map_gives_no_grasp_too():
    policy = make_policy()
    poison(policy, "actor_out")  # the actor's NaN reaches the critic's input as well
    policy.select_action(maps_batch())
    assert bool(policy.last_selection["no_grasp"][0]) and "not finite" in policy.last_selection["reason"][0]


def test_one_nan_score_at_a_valid_pixel_distrusts_the_whole_map(monkeypatch):
    policy = make_policy()
    real = policy._predict

    def with_one_nan(batch):
        maps, internals = real(batch)
        maps["q"] = maps["q"].clone()
        maps["q"][0, 3, 4] = float("nan")
        return maps, internals

    monkeypatch.setattr(policy, "_predict", with_one_nan)
    policy.select_action(maps_batch(B=1))
    assert bool(policy.last_selection["no_grasp"][0]) and "at 1 of the" in policy.last_selection["reason"][0]


def test_a_map_without_valid_depth_gives_no_grasp_with_the_reason_and_others_in_the_batch_still_grasp():
    policy = make_policy()
    valid = torch.ones(2, H, W, dtype=torch.bool)
    valid[1] = False
    action = policy.select_action(maps_batch(valid, B=2))
    sel = policy.last_selection
    assert sel["no_grasp"].tolist() == [False, True] and sel["reason"] == ["", "no pixel with valid depth in the height map"]
    assert torch.isfinite(action[0]).all() and torch.isnan(action[1]).all()


def test_an_excluded_pixel_is_never_chosen_again_until_reset():
    policy = make_policy()
    batch = maps_batch()
    policy.select_action(batch)
    first = policy.last_selection["pixel"][0].clone()
    policy.exclude_pixel(first)
    policy.select_action(batch)
    assert policy.last_selection["pixel"][0].tolist() != first.tolist()
    policy.reset()
    policy.select_action(batch)
    assert policy.last_selection["pixel"][0].tolist() == first.tolist()


def test_a_grasp_that_changed_nothing_is_not_sent_again_but_one_that_moved_the_bin_may_be():
    """`retry_exclusion_radius`: the same heights after a grasp mean it failed; the policy then keeps out of the
    disc around it until reset. A changed bin there (an object taken or moved) lets it grasp there again."""
    policy = make_policy(retry_exclusion_radius=0.02)  # 2 cm: 1.2 cells of 1.67 cm at 24x32
    radius = 0.02 / policy.grid.cell_size
    batch = maps_batch()
    policy.select_action(batch)
    first = policy.last_selection["pixel"][0].clone()
    policy.select_action(batch)  # nothing changed: the first grasp failed
    second = policy.last_selection["pixel"][0]
    assert float((second - first).float().norm()) > radius
    policy.reset()
    policy.select_action(batch)
    assert policy.last_selection["pixel"][0].tolist() == first.tolist()
    moved = {**batch, OBS_HEIGHT: batch[OBS_HEIGHT].clone()}
    moved[OBS_HEIGHT][0, 0, int(first[0]), int(first[1])] += 0.01  # 1 cm at the pick: the bin changed there
    policy.select_action(moved)
    assert policy.last_selection["pixel"][0].tolist() == first.tolist()


def test_a_greedy_pick_whose_disc_did_not_fall_failed_even_when_something_in_it_moved():
    """`retry_min_drop`: a greedy decision also counts a pick as failed where the disc's mean height fell by less
    than it (a block fell back, a neighbour was pushed in); a disc that fell by more (the object left) may be picked
    again, and an explorer keeps the "nothing moved" rule alone."""
    policy = make_policy(retry_exclusion_radius=0.02, retry_area_radius=0.0, retry_min_drop=0.02)
    radius = 0.02 / policy.grid.cell_size
    batch = maps_batch()
    policy.select_action(batch)
    first = policy.last_selection["pixel"][0].clone()
    r, c = int(first[0]), int(first[1])

    def after(change: float) -> dict[str, torch.Tensor]:
        heights = batch[OBS_HEIGHT].clone()
        heights[0, 0, max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] += change
        return {**batch, OBS_HEIGHT: heights}

    for change, explore, excluded in ((0.01, False, True), (-0.01, False, True), (-0.03, False, False),
                                      (0.01, True, False)):
        policy.reset()
        policy.select_action(batch, explore=explore)
        first = policy.last_selection["pixel"][0].clone()
        policy.select_action(after(change), explore=explore)
        moved = float((policy.last_selection["pixel"][0] - first).float().norm())
        assert (moved > radius) == excluded, (change, explore)
    plain = make_policy(retry_exclusion_radius=0.02, retry_area_radius=0.0)
    plain.load_state_dict(policy.state_dict())
    plain.select_action(batch)
    plain.select_action(after(0.01))  # something moved: the plain rule excludes nothing, as a fresh policy
    fresh = make_policy(retry_exclusion_radius=0.02, retry_area_radius=0.0)
    fresh.load_state_dict(policy.state_dict())
    fresh.select_action(after(0.01))
    assert plain.last_selection["pixel"][0].tolist() == fresh.last_selection["pixel"][0].tolist()
    with pytest.raises(ValueError, match="retry_min_drop"):
        make_policy(retry_min_drop=-0.01)


def test_a_spot_that_failed_twice_is_left_whole_but_one_failure_excludes_only_its_small_disc():
    """`retry_area_radius`: the second failure within that radius of an earlier one excludes the whole area
    around it until reset; before the second, the policy picks as with the small disc alone."""
    small = make_policy(retry_exclusion_radius=0.02)
    area_m = 0.5  # 30 cells of 1.67 cm at 24x32: two failures anywhere on the map are "near"
    batch = maps_batch()
    picks = [small.select_action(batch) for _ in range(3)]
    for failures, second_failure_counts in ((2, True), (3, False)):
        area = make_policy(retry_exclusion_radius=0.02, retry_area_radius=area_m, retry_area_failures=failures)
        area.load_state_dict(small.state_dict())
        first, second = area.select_action(batch), area.select_action(batch)
        assert torch.equal(first, picks[0]) and torch.equal(second, picks[1])  # one failure: the small disc only
        p2 = area.last_selection["pixel"][0].float()
        third = area.select_action(batch)  # the second pick failed too
        if second_failure_counts:
            p3 = area.last_selection["pixel"][0].float()
            radius = area_m / area.grid.cell_size
            assert bool(area.last_selection["no_grasp"][0]) or float((p3 - p2).norm()) > radius
        else:
            assert torch.equal(third, picks[2])
    area.reset()
    assert torch.equal(area.select_action(batch), picks[0])
    # An explorer keeps only the small disc: every online run learned without the area memory.
    small.reset()
    explored = [small.select_action(batch, explore=True) for _ in range(3)]
    explorer = make_policy(retry_exclusion_radius=0.02, retry_area_radius=area_m)
    explorer.load_state_dict(small.state_dict())
    assert all(torch.equal(explorer.select_action(batch, explore=True), p) for p in explored)
    with pytest.raises(ValueError, match="retry_area"):
        make_policy(retry_area_failures=0)


def test_min_grasp_q_declines_a_grasp_the_critic_rates_below_it():
    batch = maps_batch()
    policy = make_policy()
    policy.select_action(batch)
    q = float(policy.last_selection["q"][0])
    low = make_policy(min_grasp_q=min(0.999, max(0.0, q + 1e-3)))
    low.load_state_dict(policy.state_dict())
    action = low.select_action(batch)
    assert bool(low.last_selection["no_grasp"][0]) and torch.isnan(action).all()
    assert "min_grasp_q" in low.last_selection["reason"][0]
    with pytest.raises(ValueError, match="min_grasp_q"):
        make_policy(min_grasp_q=1.0)


def test_min_grasp_q_stops_a_greedy_decision_by_the_maps_best_q_and_never_an_explorer():
    """The rule reads the best Q on the map, not the chosen pixel's, and only a greedy decision obeys it: an
    explorer learns what its critic rates low by grasping there."""
    batch = maps_batch()
    policy = make_policy(ucb_ratio=1e4)  # the bonus decides the explorer's pick
    with torch.no_grad():
        policy.model.critic_out.bias[:, 0] += 0.5  # Q (MV's first output) inside (0, 1), where thresholds live
    policy.select_action(batch)
    best = float(policy.last_selection["q"][0])
    policy.select_action(batch, explore=True)
    explored = float(policy.last_selection["q"][0])
    assert 0 < explored < best < 1
    for threshold, greedy_grasps in (((explored + best) / 2, True), (best + 1e-3, False)):
        gated = make_policy(ucb_ratio=1e4, min_grasp_q=threshold)
        gated.load_state_dict(policy.state_dict())
        for explore in (False, True):
            gated.reset()
            gated.select_action(batch, explore=explore)
            grasps = explore or greedy_grasps
            assert bool(gated.last_selection["no_grasp"][0]) is not grasps, (threshold, explore)


def test_min_explore_score_stops_an_explorer_whose_best_score_is_below_it_and_never_a_greedy_decision():
    """An actor whose map offers nothing, not even optimistically, takes a new bin instead of grasping at nothing."""
    batch = maps_batch()
    for exploration in ("ucb", "sac"):
        policy = make_policy(exploration=exploration)
        with torch.no_grad():
            policy.model.critic_out.bias[:, 0] += 0.5
        torch.manual_seed(0)
        policy.select_action(batch, explore=True)
        explored = float(policy.last_selection["q"][0])
        assert 0 < explored < 1
        for threshold, explorer_grasps in ((1e-3, True), (0.999, False)):
            gated = make_policy(exploration=exploration, min_explore_score=threshold)
            gated.load_state_dict(policy.state_dict())
            for explore in (False, True):
                gated.reset()
                gated.select_action(batch, explore=explore)
                grasps = explorer_grasps or not explore
                assert bool(gated.last_selection["no_grasp"][0]) is not grasps, (exploration, threshold, explore)
                if not grasps:
                    assert "min_explore_score" in gated.last_selection["reason"][0]
    with pytest.raises(ValueError, match="min_explore_score"):
        make_policy(min_explore_score=1.0)


def test_without_retry_memory_the_same_heights_draw_the_same_grasp():
    policy = make_policy(retry_exclusion_radius=0.0)
    batch = maps_batch()
    picks = [policy.select_action(batch) for _ in range(2)]
    assert torch.equal(picks[0], picks[1])


def test_every_valid_pixel_refused_gives_no_grasp():
    policy = make_policy()
    valid = torch.zeros(1, H, W, dtype=torch.bool)
    valid[0, 2, 2:4] = True
    batch = maps_batch(valid)
    for _ in range(2):
        policy.select_action(batch)
        policy.exclude_pixel(policy.last_selection["pixel"][0])
    policy.select_action(batch)
    assert bool(policy.last_selection["no_grasp"][0]) and "refused" in policy.last_selection["reason"][0]


def test_a_saturated_actor_asks_only_for_tilts_the_cell_accepts():
    """Per-angle squashing allowed alpha = beta = max_tilt, a combined tilt of 0.80 rad on a 0.6 rad cell."""
    policy = make_policy()
    with torch.no_grad():
        policy.model.actor_out.bias[:, :2] = 50.0  # pre-squash (alpha, beta) far out on the diagonal
    action = policy.select_action(maps_batch())
    tilt = float(tilt_of(action[0, 3].double(), action[0, 4].double()))
    assert tilt <= policy.config.max_tilt + 1e-6
    check_grasp(GraspCommand.from_action(action[0]), load_cell())  # the cell takes it


def test_squash_tilt_is_bounded_and_near_the_identity_at_zero():
    u = torch.tensor([[[[1e-8]], [[0.0]]], [[[0.01]], [[-0.02]]], [[[30.0]], [[30.0]]]]).reshape(3, 1, 2, 1, 1)
    a = squash_tilt(u, 0.6)
    assert torch.allclose(a[:2], 0.6 * u[:2], rtol=1e-3, atol=1e-9)
    assert float(a[2].norm()) == pytest.approx(0.6, abs=1e-6) and torch.isfinite(a).all()


@pytest.mark.parametrize("height", [1e6, -5.0, 50.0])  # 50: a height in millimetres
def test_implausible_heights_are_refused_by_the_preprocessor_not_used(height):
    from lerobot_uncgrasp.policy import make_uncgrasp_pre_post_processors

    policy = make_policy()
    pre, _ = make_uncgrasp_pre_post_processors(policy.config)
    batch = maps_batch()
    batch[OBS_HEIGHT][0, 0, 3, 3] = height
    with pytest.raises(ValueError, match=r"observation.height holds 1 valid heights beyond \+-2.0 m"):
        pre(batch)
    batch[OBS_MASK][0, 0, 3, 3] = 0.0  # marked invalid: fine, it is never used
    policy.select_action(pre(batch))
    assert tuple(policy.last_selection["pixel"][0].tolist()) != (3, 3)


def test_an_empty_batch_is_refused_with_a_clear_message():
    from lerobot_uncgrasp.policy import make_uncgrasp_pre_post_processors

    policy = make_policy()
    pre, _ = make_uncgrasp_pre_post_processors(policy.config)
    batch = {k: v[:0] for k, v in maps_batch().items()}
    with pytest.raises(ValueError, match="empty batch"):
        policy.select_action(batch)
    with pytest.raises(ValueError, match="empty batch"):
        pre(batch)


# ---------------------------------------------------------------- the cell's own check
def surface(h: float = 0.05) -> tuple[object, TopDownMaps]:
    cell = load_cell()
    grid = cell.grid.resized(H, W)
    height = np.full((H, W), h, np.float32)
    mask = np.ones((H, W), bool)
    mask[0, :] = False
    return grid, TopDownMaps(color=np.zeros((H, W, 3), np.uint8), height=height, mask=mask)


def test_the_cell_refuses_a_target_off_the_observed_surface_or_without_depth():
    grid, maps = surface()
    cell = load_cell()
    x, y = grid.pixel_to_xy(10, 10)
    check_grasp(GraspCommand(x, y, grid.floor_z + 0.05, 0.0, 0.0), cell, maps, grid)  # on the surface: fine
    check_grasp(GraspCommand(x, y, grid.floor_z + 0.06, 0.0, 0.0), cell, maps, grid)  # 1 cm: within tolerance
    with pytest.raises(GraspRefused, match=r"observed surface .* is at z=0.050 m, 4.0 cm away"):
        check_grasp(GraspCommand(x, y, grid.floor_z + 0.01, 0.0, 0.0), cell, maps, grid)
    x0, y0 = grid.pixel_to_xy(0, 10)
    with pytest.raises(GraspRefused, match="no valid depth"):
        check_against_height_map(GraspCommand(x0, y0, 0.05, 0.0, 0.0), grid, maps.height, maps.mask)


def test_the_twin_cell_robot_refuses_a_grasp_off_its_observed_surface(tmp_path):
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_uncgrasp.robot.config import FrankaSuctionCellSimConfig

    robot = make_robot_from_config(FrankaSuctionCellSimConfig(
        map_height=H, map_width=W, num_objects=2, seed=4, camera_width=160, camera_height=120,
        include_camera_frames=False, calibration_dir=tmp_path / "calib",
    ))
    robot.connect()
    try:
        obs = robot.get_observation()
        height = np.where(obs[OBS_MASK][0] > 0, obs[OBS_HEIGHT][0], -1.0)
        row, col = np.unravel_index(np.argmax(height), height.shape)
        x, y = robot.grid.pixel_to_xy(row, col)
        before = [(s.name, s.position.round(6).tolist()) for s in robot.scene.object_states()]
        with pytest.raises(GraspRefused, match="observed surface"):
            robot.send_action({"x": x, "y": y, "z": float(height[row, col]) - 0.04, "alpha": 0.0, "beta": 0.0})
        assert not robot.last_outcome.executed
        assert [(s.name, s.position.round(6).tolist()) for s in robot.scene.object_states()] == before
    finally:
        robot.disconnect()


# ---------------------------------------------------------------- checkpoints at load
@pytest.fixture
def saved(tmp_path):
    policy = make_policy()
    d = tmp_path / "pretrained_model"
    policy.save_pretrained(d)
    return d


def test_nan_weights_are_refused_at_load_naming_the_file_and_tensor(saved):
    tensors = load_file(str(saved / "model.safetensors"))
    name = next(k for k in tensors if k.endswith("critic_out.weight"))
    tensors[name].view(-1)[:5] = float("nan")
    save_file(tensors, str(saved / "model.safetensors"))
    with pytest.raises(CheckpointError, match=rf"{saved / 'model.safetensors'}: tensor '{name}' holds 5 NaN"):
        UncGraspPolicy.from_pretrained(str(saved))


def test_overwritten_bytes_in_the_weights_are_refused_at_load(saved):
    f = saved / "model.safetensors"
    data = bytearray(f.read_bytes())
    data[-400:] = b"\xff" * 400  # valid header, 400 bytes of the last tensor overwritten: NaN floats
    f.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="NaN or inf"):
        UncGraspPolicy.from_pretrained(str(saved))


def test_a_truncated_model_or_broken_config_names_the_file(saved):
    f = saved / "model.safetensors"
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=rf"{f}: not a readable safetensors file"):
        UncGraspPolicy.from_pretrained(str(saved))
    (saved / "config.json").write_text('{"type": "uncgrasp", ')
    with pytest.raises(CheckpointError, match=rf"{saved / 'config.json'}: not valid JSON"):
        UncGraspPolicy.from_pretrained(str(saved))


def test_weights_missing_for_the_config_are_refused_not_left_random(saved):
    tensors = load_file(str(saved / "model.safetensors"))
    dropped = sorted(tensors)[0]
    del tensors[dropped]
    save_file(tensors, str(saved / "model.safetensors"))
    with pytest.raises(CheckpointError, match=rf"missing \['{dropped}'\]"):
        UncGraspPolicy.from_pretrained(str(saved))


def test_a_missing_local_policy_path_is_reported_as_a_missing_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such folder"):
        UncGraspPolicy.from_pretrained(str(tmp_path / "run" / "checkpoints" / "last" / "pretrained_model"))


def test_the_saved_policy_loads_back_exactly(saved):
    stored = load_file(str(saved / "model.safetensors"))
    loaded = UncGraspPolicy.from_pretrained(str(saved)).state_dict()
    assert set(stored) == set(loaded) and all(torch.equal(stored[k], loaded[k]) for k in stored)


def test_zero_map_or_camera_sizes_are_refused_not_read_as_the_default():
    from lerobot_uncgrasp.robot.config import FrankaSuctionCellSimConfig
    from lerobot_uncgrasp.sim.scene import SceneConfig

    for bad in (dict(map_height=0, map_width=64), dict(camera_width=0)):
        with pytest.raises(ValueError, match="must be a positive size"):
            SceneConfig(**bad)
        with pytest.raises(ValueError, match="must be a positive size"):
            FrankaSuctionCellSimConfig(**bad)


def test_a_corrupt_processor_file_beside_the_weights_is_named_at_load(saved):
    (saved / "policy_preprocessor.json").write_text("not json")
    with pytest.raises(CheckpointError, match=rf"{saved / 'policy_preprocessor.json'}: not valid JSON"):
        UncGraspPolicy.from_pretrained(str(saved))
