import math
from types import SimpleNamespace

import pytest
import torch

from lerobot_uncgrasp.cell.workspace import angles_from_normals, approach_from_angles
from lerobot_uncgrasp.constants import (
    GRASP_PIXEL,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    TARGET_ACTION,
    TARGET_Q,
)
from lerobot_uncgrasp.perception import normals_from_height
from lerobot_uncgrasp.policy.augmentation import augment_dense_batch, color_jitter, rotate_tilt_angles

H = W = 16


def _config(rotation=0.0, translation=0.0, jitter=0.0):
    return SimpleNamespace(augment_max_rotation=rotation, augment_max_translation=translation, augment_color_jitter=jitter)


def _rotate_by(batch, theta, monkeypatch, shift=(0.0, 0.0)):
    """Augment with a pinned motion: the sampler is replaced so the angle and shift are exact."""
    import lerobot_uncgrasp.policy.augmentation as aug

    B = batch[OBS_HEIGHT].shape[0]

    def fixed(batch_size, max_rotation, max_translation, generator=None, device="cpu", **_):
        return torch.full((batch_size,), theta), torch.tensor([shift] * batch_size, dtype=torch.float32)

    monkeypatch.setattr(aug, "random_rigid_motions", fixed)
    assert B >= 1
    return augment_dense_batch(batch, _config())


def _batch_with_tilted_patch():
    """A patch on the +x side (right columns) whose normal tilts towards +x."""
    height = torch.zeros(1, 1, H, W)
    mask = torch.ones(1, 1, H, W)
    patch = torch.zeros(1, H, W)
    patch[0, 6:10, 12:15] = 1
    normal = torch.tensor([math.sin(0.4), 0.0, math.cos(0.4)])
    alpha, beta = angles_from_normals(normal)
    action = torch.zeros(1, 2, H, W)
    action[0, 0][patch[0] > 0] = alpha
    action[0, 1][patch[0] > 0] = beta
    color = torch.rand(1, 3, H, W)
    return {OBS_COLOR: color, OBS_HEIGHT: height, OBS_MASK: mask, TARGET_Q: patch, TARGET_ACTION: action}


def test_quarter_turn_moves_plus_x_content_and_normals_to_plus_y(monkeypatch):
    batch = _batch_with_tilted_patch()
    out = _rotate_by(batch, math.pi / 2, monkeypatch)
    # The patch was in columns 12..14 (the +x side), rows 6..9 (centre); it must now sit in the top
    # rows (the +y side, row 0 is the +y edge), centred in columns.
    rows, cols = torch.nonzero(out[TARGET_Q][0] > 0, as_tuple=True)
    assert len(rows) == 12
    assert rows.max() < 4 and cols.min() >= 6 and cols.max() <= 9
    # The normal tilted to +x; now it tilts to +y: the approach direction points to -y.
    alpha, beta = out[TARGET_ACTION][0, 0, rows, cols], out[TARGET_ACTION][0, 1, rows, cols]
    normal = -approach_from_angles(alpha, beta)
    expected = torch.tensor([0.0, math.sin(0.4), math.cos(0.4)])
    assert torch.allclose(normal, expected.expand_as(normal), atol=1e-5)
    assert torch.all(out[TARGET_ACTION][0, :, out[TARGET_Q][0] == 0] == 0)  # the angles moved with the patch


def test_rotation_of_angles_matches_rotation_of_normals():
    normals = torch.nn.functional.normalize(torch.tensor([[0.3, -0.2, 0.9], [-0.1, 0.4, 0.8]]), dim=-1)
    alpha, beta = angles_from_normals(normals)
    theta = torch.tensor([0.7, -2.0])
    a2, b2 = rotate_tilt_angles(alpha, beta, theta)
    got = -approach_from_angles(a2, b2)
    c, s = torch.cos(theta), torch.sin(theta)
    want = torch.stack([c * normals[:, 0] - s * normals[:, 1], s * normals[:, 0] + c * normals[:, 1], normals[:, 2]], -1)
    assert torch.allclose(got, want, atol=1e-5)


def test_flat_floor_stays_flat_and_outside_becomes_invalid():
    height = torch.full((4, 1, H, W), 0.05)
    mask = torch.ones(4, 1, H, W)
    batch = {OBS_HEIGHT: height, OBS_MASK: mask, TARGET_Q: torch.ones(4, H, W)}
    out = augment_dense_batch(batch, _config(rotation=math.pi, translation=3.0), torch.Generator().manual_seed(0))
    valid = out[OBS_MASK] > 0.5
    assert torch.allclose(out[OBS_HEIGHT][valid], torch.tensor(0.05), atol=1e-6)
    assert torch.all(out[OBS_HEIGHT][~valid] == 0)
    # Random rotations + translations bring cells from outside the grid in: they must be invalid.
    assert (~valid).any() and valid.any()
    assert torch.all(out[TARGET_Q][~valid[:, 0]] == 0)
    normals = normals_from_height(out[OBS_HEIGHT], out[OBS_MASK], cell_size=0.003125, smoothing=0)
    assert torch.allclose(normals[:, 2][valid[:, 0]], torch.tensor(1.0), atol=1e-6)


def test_invalid_cells_never_leak_into_heights(monkeypatch):
    height = torch.full((1, 1, H, W), 0.1)
    mask = torch.ones(1, 1, H, W)
    mask[..., :, ::2] = 0  # every other column invalid, height 0 there
    height = height * mask
    out = _rotate_by({OBS_HEIGHT: height, OBS_MASK: mask}, 0.3, monkeypatch)
    valid = out[OBS_MASK] > 0.5
    assert valid.any()
    assert torch.allclose(out[OBS_HEIGHT][valid], torch.tensor(0.1), atol=1e-6)


def test_identity_motion_keeps_every_map(monkeypatch):
    batch = _batch_with_tilted_patch()
    batch[OBS_HEIGHT] = torch.rand(1, 1, H, W)
    out = _rotate_by(batch, 0.0, monkeypatch)
    for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK, TARGET_Q):
        assert torch.allclose(out[key], batch[key], atol=1e-6), key
    assert torch.allclose(out[TARGET_ACTION], batch[TARGET_ACTION], atol=1e-6)


def test_translation_moves_towards_plus_x_and_plus_y(monkeypatch):
    height = torch.zeros(1, 1, H, W)
    height[0, 0, 8, 8] = 0.1
    out = _rotate_by({OBS_HEIGHT: height, OBS_MASK: torch.ones(1, 1, H, W)}, 0.0, monkeypatch, shift=(2.0, 3.0))
    r, c = torch.nonzero(out[OBS_HEIGHT][0, 0] > 0.05, as_tuple=True)
    assert (r.item(), c.item()) == (5, 10)  # +3 cells in y is 3 rows up; +2 in x is 2 columns right


def test_grasp_pixel_moves_with_the_scene(monkeypatch):
    height = torch.zeros(2, 1, H, W)
    height[0, 0, 8, 13] = 0.1
    height[1, 0, 8, 8] = 0.1
    batch = {OBS_HEIGHT: height, OBS_MASK: torch.ones(2, 1, H, W), GRASP_PIXEL: torch.tensor([[8, 13], [8, 8]])}
    out = _rotate_by(batch, math.pi / 2, monkeypatch, shift=(0.0, 6.0))
    # Sample 0's pixel would leave the grid (row 8 - 5.5 - 6 < 0): it keeps its geometry.
    assert out[GRASP_PIXEL].dtype == torch.int64
    assert out[GRASP_PIXEL][0].tolist() == [8, 13] and out[OBS_HEIGHT][0, 0, 8, 13] > 0.05
    r, c = out[GRASP_PIXEL][1].tolist()
    assert out[OBS_HEIGHT][1, 0, r, c] > 0.05


def test_color_jitter_only_touches_color():
    gen = torch.Generator().manual_seed(1)
    batch = _batch_with_tilted_patch()
    batch[OBS_HEIGHT] = torch.rand(1, 1, H, W)
    out = augment_dense_batch(batch, _config(jitter=0.5), gen)
    assert not torch.allclose(out[OBS_COLOR], batch[OBS_COLOR])
    assert out[OBS_COLOR].min() >= 0 and out[OBS_COLOR].max() <= 1
    for key in (OBS_HEIGHT, OBS_MASK, TARGET_Q, TARGET_ACTION):
        assert torch.allclose(out[key], batch[key], atol=1e-6), key


def test_color_jitter_zero_strength_is_identity():
    color = torch.rand(2, 3, 4, 4)
    assert torch.equal(color_jitter(color, 0.0), color)


def test_missing_config_fields_take_defaults_and_bad_shapes_fail():
    batch = _batch_with_tilted_patch()
    out = augment_dense_batch(batch, SimpleNamespace(), torch.Generator().manual_seed(0))
    assert out[OBS_COLOR].shape == batch[OBS_COLOR].shape
    with pytest.raises(ValueError, match="target.q"):
        augment_dense_batch({**batch, TARGET_Q: torch.zeros(1, H + 1, W)}, None)
    with pytest.raises(KeyError):
        augment_dense_batch({OBS_COLOR: batch[OBS_COLOR]}, None)


@pytest.mark.parametrize("crop", [None, (8, 8)])
def test_quarter_turns_move_heights_without_blending_them(crop):
    """With `augment_quarter_turns` every augmented height is one of the input's (the maps stay as sharp as
    the camera's, as at test time); a continuous rotation blends neighbours into new values."""
    from lerobot_uncgrasp.policy.augmentation import crop_dense_batch, random_rigid_motions

    theta, shift = random_rigid_motions(400, math.pi, 8.0, quarter_turns=True)
    turns = torch.round(theta / (math.pi / 2))
    assert torch.allclose(theta, turns * math.pi / 2) and set(turns.tolist()) == {0.0, 1.0, 2.0, 3.0}
    assert torch.equal(shift, shift.round()) and shift.abs().max() == 8
    g = torch.Generator().manual_seed(0)
    height = torch.rand(1, 1, H, W, generator=g).expand(16, -1, -1, -1).contiguous() + 0.1
    batch = {OBS_COLOR: torch.rand(16, 3, H, W, generator=g), OBS_HEIGHT: height, OBS_MASK: torch.ones(16, 1, H, W),
             TARGET_Q: torch.rand(16, H, W, generator=g), TARGET_ACTION: torch.zeros(16, 2, H, W)}

    def farthest_from_an_input_height(quarter_turns: bool) -> float:
        config = SimpleNamespace(**vars(_config(math.pi, 4.0)), augment_quarter_turns=quarter_turns)
        out = (augment_dense_batch(batch, config, torch.Generator().manual_seed(1)) if crop is None
               else crop_dense_batch(batch, crop, 0, config, generator=torch.Generator().manual_seed(1)))
        seen = out[OBS_HEIGHT][out[OBS_MASK] > 0.5]
        return float((seen[:, None] - height[0].flatten()[None]).abs().min(dim=1).values.max())

    assert farthest_from_an_input_height(True) < 1e-5
    assert farthest_from_an_input_height(False) > 1e-2


def test_a_grasp_transition_turns_with_its_scene(monkeypatch):
    """The executed cell moves with the maps, and the executed (alpha, beta) turn by the scene's angle:
    a grasp tilted to +x on a patch at the +x side is, after a quarter turn, a grasp tilted to +y on
    the patch now at the +y side. Its x, y, z stay as executed."""
    from lerobot_uncgrasp.constants import ACTION

    height = torch.zeros(1, 1, H, W)
    height[0, 0, 6:10, 12:15] = 0.04
    alpha, beta = angles_from_normals(torch.tensor([[math.sin(0.4), 0.0, math.cos(0.4)]]))
    batch = {OBS_HEIGHT: height, OBS_MASK: torch.ones(1, 1, H, W), GRASP_PIXEL: torch.tensor([[7, 13]]),
             ACTION: torch.tensor([[0.5, 0.1, 0.04, float(alpha[0]), float(beta[0])]])}
    out = _rotate_by(batch, math.pi / 2, monkeypatch)
    r, c = out[GRASP_PIXEL][0].tolist()
    assert r < 4 and 6 <= c <= 9  # the +y side, centred in columns
    assert out[OBS_HEIGHT][0, 0, r, c] == pytest.approx(0.04)  # still on the patch
    normal = -approach_from_angles(out[ACTION][:, 3], out[ACTION][:, 4])[0]
    assert torch.allclose(normal, torch.tensor([0.0, math.sin(0.4), math.cos(0.4)]), atol=1e-5)
    assert torch.equal(out[ACTION][0, :3], batch[ACTION][0, :3])


def test_the_policy_augments_transitions_only_in_training_and_only_when_asked():
    from lerobot_uncgrasp.constants import ACTION, REWARD
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy

    g = torch.Generator().manual_seed(0)
    B, H, W = 4, 12, 16  # the workspace's 4:3 on square cells
    batch = {OBS_COLOR: torch.rand(B, 3, H, W, generator=g), OBS_HEIGHT: 0.05 * torch.rand(B, 1, H, W, generator=g),
             OBS_MASK: torch.ones(B, 1, H, W), GRASP_PIXEL: torch.tensor([[8, 8]] * B),
             ACTION: torch.tensor([[0.5, 0.0, 0.02, 0.2, -0.1]] * B), REWARD: torch.tensor([[1.0], [0.0], [1.0], [0.0]])}
    losses = {}
    for augment in (False, True):
        torch.manual_seed(0)
        policy = UncGraspPolicy(UncGraspConfig(map_height=H, map_width=W, device="cpu", trunk_channels=[4, 8], trunk_blocks=1,
                                               head_hidden=4, ensemble_size=2, bootstrap="none", augment_transitions=augment))
        policy.train()
        torch.manual_seed(1)
        losses[augment] = float(policy.forward(dict(batch))[0].detach())
        policy.eval()
        torch.manual_seed(1)
        losses[augment, "eval"] = float(policy.forward(dict(batch))[0])
    assert losses[True] != pytest.approx(losses[False])  # the transitions were moved and turned
    assert losses[True, "eval"] == pytest.approx(losses[False, "eval"])  # never outside training
    assert math.isfinite(losses[True])
