"""Property-based tests (hypothesis, few small draws): whatever maps the policy is given, it either
refuses them with a ValueError or commands only grasps the cell accepts; the env's action space
holds only grasps that pass the cell's checks."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lerobot_uncgrasp.cell.grasp import GraspCommand, GraspRefused, check_against_height_map, check_grasp
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.cell.workspace import tilt_of
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.envs.configs import grasp_env_spaces
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

H, W = 12, 16  # square cells on the 0.40 x 0.30 m workspace
FEW = settings(max_examples=12, deadline=None, derandomize=True, database=None,
               suppress_health_check=[HealthCheck.function_scoped_fixture])
pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def policy_and_pre():
    torch.manual_seed(0)
    policy = UncGraspPolicy(UncGraspConfig(map_height=H, map_width=W, device="cpu", trunk_channels=[4, 8], trunk_blocks=1,
                                           head_hidden=8)).eval()
    with torch.no_grad():  # push the actor towards the cone's edge, where per-angle squashing went wrong
        policy.model.actor_out.bias[:, :2] = 3.0
    pre, _ = make_uncgrasp_pre_post_processors(policy.config)
    return policy, pre


special = st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, 1e6, -1e6, 50.0])
height_value = st.one_of(st.floats(-0.05, 0.3, allow_nan=False), special)


@st.composite
def observations(draw):
    B = draw(st.integers(1, 2))
    cells = B * H * W
    heights = draw(st.lists(height_value, min_size=cells, max_size=cells))
    valid = draw(st.lists(st.booleans(), min_size=cells, max_size=cells))
    uint8 = draw(st.booleans())
    g = torch.Generator().manual_seed(draw(st.integers(0, 2**16)))
    color = torch.randint(0, 256, (B, 3, H, W), generator=g, dtype=torch.uint8) if uint8 else torch.rand(B, 3, H, W, generator=g)
    return {
        OBS_COLOR: color,
        OBS_HEIGHT: torch.tensor(heights, dtype=torch.float32).reshape(B, 1, H, W),
        OBS_MASK: torch.tensor(valid, dtype=torch.float32).reshape(B, 1, H, W),
    }


@FEW
@given(obs=observations(), explore=st.booleans())
def test_any_maps_are_refused_clearly_or_give_only_grasps_the_cell_accepts(policy_and_pre, obs, explore):
    policy, pre = policy_and_pre
    cell = load_cell()
    grid = policy.config.grid
    try:
        batch = pre(obs)
    except ValueError as e:  # the only refusal: valid heights beyond +-2 m (units, calibration)
        assert "beyond" in str(e)
        h, m = obs[OBS_HEIGHT], obs[OBS_MASK] > 0.5
        assert bool((m & torch.isfinite(h) & (h.abs() > 2.0)).any())
        return
    action = policy.select_action(batch, explore=explore)
    sel = policy.last_selection
    mask, height = batch[OBS_MASK][:, 0] > 0.5, batch[OBS_HEIGHT][:, 0]
    for b in range(action.shape[0]):
        if bool(sel["no_grasp"][b]):
            assert torch.isnan(action[b]).all() and sel["reason"][b]
            assert not mask[b].any() or "refused" in sel["reason"][b] or "not finite" in sel["reason"][b]
            continue
        row, col = sel["pixel"][b].tolist()
        assert bool(mask[b, row, col]) and torch.isfinite(action[b]).all()
        cmd = GraspCommand.from_action(action[b])
        assert float(tilt_of(np.float64(cmd.alpha), np.float64(cmd.beta))) <= cell.max_tilt + 1e-6
        check_against_height_map(cmd, grid, height[b].numpy(), mask[b].numpy())  # on the observed surface
        z_lo, z_hi = cell.grasp_z_limits
        if z_lo <= cmd.z <= z_hi:
            check_grasp(cmd, cell)  # workspace, z limits, tilt: the cell takes it


@FEW
@given(seed=st.integers(0, 2**31 - 1))
def test_every_sample_of_the_env_action_space_passes_the_cells_checks(seed):
    cell = load_cell()
    _, space = grasp_env_spaces(cell.grid, cell)
    space.seed(seed)
    for _ in range(20):
        a = space.sample()
        assert space.contains(a)
        check_grasp(GraspCommand.from_action(a), cell)


finite_or_not = st.one_of(st.floats(-1.0, 1.0, allow_nan=False), special)


@FEW
@given(values=st.lists(finite_or_not, min_size=5, max_size=5))
def test_the_action_space_and_the_cells_check_agree_on_every_action(values):
    cell = load_cell()
    _, space = grasp_env_spaces(cell.grid, cell)
    a = np.asarray(values, dtype=np.float32)
    try:
        check_grasp(GraspCommand.from_action(a), cell)
        accepted = True
    except GraspRefused:
        accepted = False
    assert space.contains(a) == accepted, (a, accepted)
