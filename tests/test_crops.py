"""The online learner's local step (receptive-field crops, full resolution decoded at the executed
pixel only) against the full-map step: same loss, same gradients; and the receptive field it uses."""

from types import SimpleNamespace

import pytest
import torch
import torch.nn.functional as F
from small_nets import STRIDE4_NET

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
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, augmentation
from lerobot_uncgrasp.policy.nets import EnsembleTrunk, bilinear_at, crop_window, gather_pixels, receptive_crops
from lerobot_uncgrasp.policy.processor_uncgrasp import BOOTSTRAP_WEIGHTS


def _transition_batch(B: int, H: int, W: int, pixels: torch.Tensor, N: int) -> dict:
    g = torch.Generator().manual_seed(1)
    height = torch.rand(B, 1, H, W, generator=g) * 0.05
    mask = (torch.rand(B, 1, H, W, generator=g) > 0.1).float()
    return {
        OBS_COLOR: torch.rand(B, 3, H, W, generator=g),
        OBS_HEIGHT: height * mask,
        OBS_MASK: mask,
        ACTION: torch.cat([torch.rand(B, 3, generator=g), (torch.rand(B, 2, generator=g) - 0.5) * 0.8], dim=1),
        GRASP_PIXEL: pixels,
        REWARD: torch.randint(0, 2, (B, 1), generator=g).float(),
        BOOTSTRAP_WEIGHTS: torch.poisson(torch.ones(B, N), generator=g),
    }


def _loss_and_grads(policy: UncGraspPolicy, batch: dict, local: bool, seed: int = 3):
    policy.config.local_transition_loss = local
    policy.zero_grad(set_to_none=True)
    torch.manual_seed(seed)  # the SAC actor's noise: drawn with the same shape on both paths
    loss, logs = policy.forward(dict(batch))
    loss.backward()
    grads = {n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None}
    return loss.detach(), logs, grads


@pytest.mark.parametrize(
    ("critic", "exploration", "H", "W"),
    [("mv", "ucb", 48, 64), ("qr", "sac", 48, 64), ("mv", "sac", 54, 72)],  # 54 is no multiple of the stride
)
def test_local_step_has_the_full_maps_loss_and_gradients(critic, exploration, H, W, one_torch_thread):
    N, B = 2, 6
    cfg = UncGraspConfig(map_height=H, map_width=W, ensemble_size=N, critic=critic, exploration=exploration,
                         num_quantiles=4, device="cpu", **STRIDE4_NET)
    policy = UncGraspPolicy(cfg).train()
    # Corners, edges and the middle, plus one "no grasp" sample (pixel -1, -1).
    pixels = torch.tensor([[0, 0], [H - 1, W - 1], [H // 2, 1], [3, W // 2 + 3], [H // 2 + 1, W // 2 - 2], [-1, -1]])
    batch = _transition_batch(B, H, W, pixels, N)

    crops, _ = receptive_crops([batch[OBS_HEIGHT]], pixels.clamp_min(0), policy.input_radius(), policy.model.stride)
    assert crops[0].shape[-1] < W, "the test must exercise real crops"

    loss_full, logs_full, grads_full = _loss_and_grads(policy, batch, local=False)
    loss_local, logs_local, grads_local = _loss_and_grads(policy, batch, local=True)
    torch.testing.assert_close(loss_local, loss_full, rtol=1e-5, atol=1e-6)
    for key in ("critic_grasp_loss", "q_grasp", "actor_loss"):
        assert logs_local[key] == pytest.approx(logs_full[key], rel=1e-5, abs=1e-6)
    assert grads_local.keys() == grads_full.keys()
    for name, g in grads_full.items():
        torch.testing.assert_close(grads_local[name], g, rtol=1e-4, atol=1e-6, msg=lambda m, n=name: f"{n}: {m}")
    assert any(g.abs().sum() > 0 for g in grads_full.values())


def test_receptive_field_radius_bounds_what_an_output_cell_sees(one_torch_thread):
    trunk = EnsembleTrunk(members=1, cin=2, channels=STRIDE4_NET["trunk_channels"], blocks=STRIDE4_NET["trunk_blocks"])
    radius, stride = trunk.receptive_field_radius(), trunk.stride
    assert stride == 4
    H = W = 2 * radius + 4 * stride
    worst = None
    for offset in range(stride):  # every position of the output cell on the coarsest grid
        p = H // 2 + offset
        x = torch.randn(1, 2, H, W, requires_grad=True)
        trunk(x)[0, :, p, p].sum().backward()
        rows, cols = torch.nonzero(x.grad.abs().sum(dim=(0, 1)), as_tuple=True)
        reach = int(max((rows - p).abs().max(), (cols - p).abs().max()))
        assert reach <= radius  # sound: nothing beyond the radius ever reaches the output
        worst = reach if worst is None else max(worst, reach)
    assert worst >= radius - 1  # and tight: the walk over the layers does not overestimate


def test_forward_at_equals_the_full_forward_gathered(one_torch_thread):
    trunk = EnsembleTrunk(members=3, cin=8, channels=[4, 6, 8], blocks=1)
    x = torch.randn(5, 8, 26, 35)  # sizes that do not halve evenly
    pixels = torch.tensor([[0, 0], [25, 34], [13, 7], [1, 33], [24, 1]])
    full = gather_pixels(trunk(x), pixels).reshape(5, 3, 4)
    torch.testing.assert_close(trunk.forward_at(x, pixels), full, rtol=1e-5, atol=1e-6)


def test_bilinear_at_matches_interpolate():
    maps = torch.randn(4, 3, 7, 9)
    pixels = torch.tensor([[0, 0], [12, 16], [5, 8], [6, 0]])
    full = F.interpolate(maps, size=(13, 17), mode="bilinear", align_corners=False)
    torch.testing.assert_close(bilinear_at(maps, pixels, (13, 17)), gather_pixels(full, pixels))


def test_crop_windows_hold_the_radius_and_stay_on_the_grid():
    centres = torch.arange(0, 64)
    n, start = crop_window(64, centres, radius=9, stride=4)
    assert n < 64 and n % 4 == 0
    assert bool((start % 4 == 0).all()) and bool((start >= 0).all()) and bool((start + n <= 64).all())
    assert bool(((start <= (centres - 9).clamp_min(0)) & (start + n > (centres + 9).clamp_max(63))).all())
    assert crop_window(62, centres.clamp_max(61), radius=9, stride=4)[0] == 62  # not a multiple of the stride
    assert crop_window(20, centres.clamp_max(19), radius=9, stride=4)[0] == 20  # the window would not be shorter


def _dense_batch(B: int, H: int, W: int) -> dict:
    g = torch.Generator().manual_seed(2)
    mask = (torch.rand(B, 1, H, W, generator=g) > 0.1).float()
    return {
        OBS_COLOR: torch.rand(B, 3, H, W, generator=g),
        OBS_HEIGHT: torch.rand(B, 1, H, W, generator=g) * 0.05 * mask,
        OBS_MASK: mask,
        TARGET_Q: torch.rand(B, H, W, generator=g),
        TARGET_ACTION: (torch.rand(B, 2, H, W, generator=g) - 0.5) * 0.6,
    }


def _window(x: torch.Tensor, origin: torch.Tensor, h: int, w: int) -> torch.Tensor:
    return torch.stack([x[b, ..., r:r + h, c:c + w] for b, (r, c) in enumerate(origin.tolist())])


@pytest.mark.parametrize("augment", [False, True])
def test_dense_crop_equals_the_augmented_full_map_cut_to_the_window(augment, monkeypatch):
    B, H, W, h, w, m = 3, 24, 32, 12, 16, 2
    batch = _dense_batch(B, H, W)
    theta, shift = torch.tensor([0.7, -2.0, 0.0]), torch.tensor([[1.5, -2.0], [0.0, 3.0], [0.0, 0.0]])
    monkeypatch.setattr(augmentation, "random_rigid_motions", lambda *a, **k: (theta, shift))
    config = SimpleNamespace(augment_color_jitter=0.0)
    full = augmentation.augment_dense_batch(batch, config) if augment else batch
    crop = augmentation.crop_dense_batch(batch, (h, w), m, config, augment=augment, generator=torch.Generator().manual_seed(0))
    origin = crop[augmentation.CROP_ORIGIN]
    for key in (TARGET_Q, TARGET_ACTION):
        torch.testing.assert_close(crop[key], _window(full[key], origin, h, w), atol=1e-5, rtol=1e-5)
    for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK):
        assert crop[key].shape[-2:] == (h + 2 * m, w + 2 * m)
        torch.testing.assert_close(crop[key][..., m:m + h, m:m + w], _window(full[key], origin, h, w), atol=1e-5, rtol=1e-5)


def test_color_jitter_of_a_window_with_the_images_mean_equals_the_jittered_image_cut():
    color = torch.rand(2, 3, 24, 32)
    color[..., : 16] = 0.9  # a bright half: the window's own mean would differ a lot from the image's
    full = augmentation.color_jitter(color, 0.5, torch.Generator().manual_seed(5))
    image_mean = (0.299 * color[:, 0] + 0.587 * color[:, 1] + 0.114 * color[:, 2]).mean(dim=(1, 2))
    window = augmentation.color_jitter(color[..., 8:24], 0.5, torch.Generator().manual_seed(5), image_mean)
    torch.testing.assert_close(window, full[..., 8:24])
    own_mean = augmentation.color_jitter(color[..., 8:24], 0.5, torch.Generator().manual_seed(5))
    assert not torch.allclose(own_mean, full[..., 8:24], atol=1e-3)


def test_dense_crop_network_input_is_exact_inside_the_window(one_torch_thread):
    H, W = 48, 64
    cfg = UncGraspConfig(map_height=H, map_width=W, ensemble_size=2, augmentation=False, dense_crop=[24, 32],
                         device="cpu", **STRIDE4_NET)
    policy = UncGraspPolicy(cfg).train()
    batch = _dense_batch(4, H, W)
    torch.manual_seed(0)
    _, x_crop, cropped = policy._cropped_dense_inputs(batch, policy._dense_crop_size())
    _, x_full = policy._inputs(batch)
    torch.manual_seed(0)
    origin = augmentation.crop_dense_batch(batch, (24, 32), 2, augment=False)[augmentation.CROP_ORIGIN]
    torch.testing.assert_close(x_crop, _window(x_full, origin, 24, 32))  # normals included
    torch.testing.assert_close(cropped[TARGET_Q], _window(batch[TARGET_Q], origin, 24, 32))


def test_dense_crop_trains_and_a_map_not_larger_than_the_crop_is_used_whole(one_torch_thread):
    H, W = 24, 32
    batch = _dense_batch(4, H, W)
    for crop, expected in (([12, 16], (12, 16)), ([24, 64], None), (None, None)):
        cfg = UncGraspConfig(map_height=H, map_width=W, ensemble_size=2, dense_crop=crop, device="cpu", **STRIDE4_NET)
        policy = UncGraspPolicy(cfg).train()
        assert policy._dense_crop_size() == expected
        loss, logs = policy.forward(batch)
        loss.backward()
        grads = [p.grad for p in policy.parameters() if p.grad is not None]
        assert torch.isfinite(loss) and "critic_dense_loss" in logs
        assert grads and all(torch.isfinite(g).all() for g in grads) and any(g.abs().sum() > 0 for g in grads)
    with pytest.raises(ValueError, match="dense_crop"):
        UncGraspPolicy(UncGraspConfig(map_height=H, map_width=W, dense_crop=[0, 4], **STRIDE4_NET)).train().forward(batch)


def test_the_outcome_disc_teaches_the_executed_cells_same_surface_neighbours(one_torch_thread):
    """With `outcome_disc_radius` the critic's grasp loss is the mean of the full map's loss over the
    disc's cells on the executed cell's surface: a cell across a height step, or outside the map, takes
    no part. Computed from one crop per transition."""
    H, W, N = 48, 64, 2
    cfg = UncGraspConfig(map_height=H, map_width=W, ensemble_size=N, device="cpu", bootstrap="none",
                         outcome_disc_radius=0.013, **STRIDE4_NET)  # 2.08 cells of 6.25 mm: 13 cells
    policy = UncGraspPolicy(cfg).train()
    batch = _transition_batch(3, H, W, torch.tensor([[24, 32], [0, 0], [-1, -1]]), N)
    batch[OBS_HEIGHT] = torch.full((3, 1, H, W), 0.02)
    batch[OBS_HEIGHT][0, 0, 25, 33] = 0.04  # another surface, 2 cm up, inside the first disc
    batch[OBS_MASK] = torch.ones(3, 1, H, W)
    batch.pop(BOOTSTRAP_WEIGHTS)
    _, logs = policy.forward(dict(batch))

    obs, x = policy._inputs(batch)
    _, critic_emb = policy.model.encode(x)
    executed, reward = batch[ACTION][:, 3:5], batch[REWARD][:, 0]
    offsets = [(dr, dc) for dr in range(-2, 3) for dc in range(-2, 3) if dr * dr + dc * dc <= 4]
    assert len(offsets) == 13
    expected = []
    for b, (r, c), skip in [(0, (24, 32), {(1, 1)}), (1, (0, 0), set())]:
        cells = [(r + dr, c + dc) for dr, dc in offsets if (dr, dc) not in skip and 0 <= r + dr < H and 0 <= c + dc < W]
        pix = torch.tensor(cells)
        out = policy.model.critic_at(critic_emb[b:b + 1].expand(len(cells), *critic_emb.shape[1:]), pix,
                                     executed[b:b + 1].expand(len(cells), 2))
        expected.append(policy._critic_pixel_loss(out, reward[b].expand(len(cells), 1)).mean(dim=0))  # (N,)
        assert len(cells) == (12 if b == 0 else 6)
    assert logs["critic_grasp_loss"] == pytest.approx(float(torch.stack(expected).mean()), rel=1e-5)
    with pytest.raises(ValueError, match="local_transition_loss"):
        UncGraspConfig(map_height=H, map_width=W, outcome_disc_radius=0.01, local_transition_loss=False)
