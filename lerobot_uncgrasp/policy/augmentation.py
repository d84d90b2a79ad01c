"""Training-time augmentation of dense grasp batches: a rigid motion of the bin plus color jitter.

One random rotation about the vertical axis and one translation on the grid per sample, applied
to every top-down map *and* to the target approach directions, so that the supervision stays
physically consistent (a rotated box top still asks for a grasp along its rotated normal).

Conventions (see `lerobot_uncgrasp.cell.workspace`): columns run along +x, rows along -y, so a
positive angle turns the scene counter-clockwise seen from above (+x goes to +y), and a positive
translation moves it towards +x (columns) and +y (rows decreasing).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from lerobot_uncgrasp.cell.workspace import angles_from_normals, approach_from_angles
from lerobot_uncgrasp.constants import (
    ACTION,
    GRASP_PIXEL,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    TARGET_ACTION,
    TARGET_Q,
)

# Defaults used when the policy config lacks a field (the paper gives no magnitudes).
DEFAULT_MAX_ROTATION = math.pi  # [rad]: the bin has no preferred yaw for a suction cup
DEFAULT_MAX_TRANSLATION = 8.0  # [cells]
DEFAULT_COLOR_JITTER = 0.2  # relative strength of brightness, contrast and saturation changes
CROP_ORIGIN = "crop.origin"  # (B, 2) long: the (row, col) on the full map of each window's first cell


def _param(config, name: str, default: float) -> float:
    value = getattr(config, name, None)
    return float(default if value is None else value)


def random_rigid_motions(
    batch_size: int,
    max_rotation: float,
    max_translation: float,
    generator: torch.Generator | None = None,
    device: torch.device | str = "cpu",
    quarter_turns: bool = False,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Uniform angles (B,) in [-max_rotation, max_rotation] and translations (B, 2) = (tx, ty) in
    cells in [-max_translation, max_translation]. With `quarter_turns` the angle is a multiple of
    pi/2 within that range and the translation whole cells: every cell then lands on a cell centre,
    so resampling moves values without blending them (the maps stay as sharp as the camera's)."""
    u = torch.rand(batch_size, 3, generator=generator).to(device)
    theta = (2 * u[:, 0] - 1) * max_rotation
    shift = (2 * u[:, 1:] - 1) * max_translation
    if quarter_turns:
        turns = math.floor(max_rotation / (math.pi / 2) + 1e-6)
        if turns >= 2:  # the whole circle: each of the four turns equally likely
            k = torch.floor(u[:, 0] * 4).clamp(max=3)
        else:
            k = torch.floor(u[:, 0] * (2 * turns + 1)).clamp(max=2 * turns) - turns
        theta, shift = k * (math.pi / 2), shift.round()
    return theta, shift


def _motions(config, batch_size: int, generator: torch.Generator | None, device) -> tuple[torch.Tensor, torch.Tensor]:
    return random_rigid_motions(
        batch_size, _param(config, "augment_max_rotation", DEFAULT_MAX_ROTATION),
        _param(config, "augment_max_translation", DEFAULT_MAX_TRANSLATION), generator, device,
        quarter_turns=bool(getattr(config, "augment_quarter_turns", False)),
    )


def _sampling_grid(theta: torch.Tensor, shift: torch.Tensor, height: int, width: int,
                   rows: torch.Tensor | None = None, cols: torch.Tensor | None = None) -> torch.Tensor:
    """grid_sample grid (B, h, w, 2): where each output cell reads the (height, width) input.

    The scene moves by p_out = R(theta) (p_in - c) + c + t in metric cell units with y up, so each
    output cell reads p_in = R(-theta) (p_out - c - t) + c. The output cells are the whole map, or
    per-sample windows of it: rows (B, h) and cols (B, w) (indices on the full map, any integers).
    """
    device, dtype = theta.device, torch.float32
    B = theta.shape[0]
    rows = torch.arange(height, device=device, dtype=dtype).expand(B, height) if rows is None else rows.to(dtype)
    cols = torch.arange(width, device=device, dtype=dtype).expand(B, width) if cols is None else cols.to(dtype)
    v, u = rows[:, :, None], cols[:, None, :]
    X = (u - (width - 1) / 2) - shift[:, 0, None, None]  # along +x
    Y = (-(v - (height - 1) / 2)) - shift[:, 1, None, None]  # along +y (rows run along -y)
    c, s = torch.cos(theta)[:, None, None], torch.sin(theta)[:, None, None]
    X_in = c * X + s * Y
    Y_in = -s * X + c * Y
    u_in = X_in + (width - 1) / 2
    v_in = -Y_in + (height - 1) / 2
    # Normalised coordinates for align_corners=False: pixel centres at (2i + 1) / n - 1.
    return torch.stack([(2 * u_in + 1) / width - 1, (2 * v_in + 1) / height - 1], dim=-1)


def transform_pixels(pixels: torch.Tensor, theta: torch.Tensor, shift: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Where integer cells (B, 2) = (row, col) land under the motion, rounded, as (B, 2) float."""
    row, col = pixels[:, 0].float(), pixels[:, 1].float()
    X = col - (width - 1) / 2
    Y = -(row - (height - 1) / 2)
    c, s = torch.cos(theta), torch.sin(theta)
    X_out = c * X - s * Y + shift[:, 0]
    Y_out = s * X + c * Y + shift[:, 1]
    return torch.stack([-Y_out + (height - 1) / 2, X_out + (width - 1) / 2], dim=-1).round()


def rotate_tilt_angles(alpha: torch.Tensor, beta: torch.Tensor, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Turn the grasp tilt (alpha, beta) (B, ...) about the vertical axis by theta (B,): angles ->
    outward normal n = -approach -> R_z(theta) n -> angles."""
    normal = -approach_from_angles(alpha, beta)  # (B, ..., 3)
    shape = (-1,) + (1,) * (alpha.ndim - 1)
    c, s = torch.cos(theta).reshape(shape), torch.sin(theta).reshape(shape)
    nx, ny, nz = normal.unbind(-1)
    rotated = torch.stack([c * nx - s * ny, s * nx + c * ny, nz], dim=-1)
    return angles_from_normals(rotated)


def _gray(color: torch.Tensor) -> torch.Tensor:
    return 0.299 * color[:, 0:1] + 0.587 * color[:, 1:2] + 0.114 * color[:, 2:3]


def color_jitter(color: torch.Tensor, strength: float, generator: torch.Generator | None = None,
                 image_gray_mean: torch.Tensor | None = None) -> torch.Tensor:
    """Per-sample brightness, contrast and saturation factors in [1 - strength, 1 + strength] on
    color (B, 3, H, W) in [0, 1]; clamped back to [0, 1]. Contrast scales about the image's mean
    gray: of `color` itself, or `image_gray_mean` (B,) when `color` is a crop of a larger image."""
    if strength <= 0:
        return color
    B = color.shape[0]
    factors = (1 + (2 * torch.rand(B, 3, generator=generator) - 1) * strength).to(color)
    brightness, contrast, saturation = (factors[:, i, None, None, None] for i in range(3))
    out = color * brightness
    if image_gray_mean is None:
        mean = _gray(out).mean(dim=(2, 3), keepdim=True)
    else:
        mean = image_gray_mean.to(out).reshape(B, 1, 1, 1) * brightness
    out = (out - mean) * contrast + mean
    gray = _gray(out)
    out = (out - gray) * saturation + gray
    return out.clamp(0.0, 1.0)


def _warp(x: torch.Tensor, grid: torch.Tensor, mode: str) -> torch.Tensor:
    return F.grid_sample(x, grid, mode=mode, padding_mode="zeros", align_corners=False)


def augment_dense_batch(
    batch: dict[str, torch.Tensor], config=None, generator: torch.Generator | None = None
) -> dict[str, torch.Tensor]:
    """Rotate/translate every map of a batch consistently and jitter its color; returns a new dict.

    Transformed when present: OBS_COLOR (B, 3, H, W) bilinear; OBS_HEIGHT (B, 1, H, W) bilinear over
    valid cells only (invalid zeros never leak into heights); OBS_MASK (B, 1, H, W), TARGET_Q (B, H, W),
    TARGET_ACTION (B, 2, H, W) nearest. Cells brought in from outside the grid are invalid (mask 0,
    Q 0). TARGET_ACTION's (alpha, beta) are turned by the
    same angle. GRASP_PIXEL (B, 2) moves with the scene; a sample whose pixel would leave the grid
    keeps its original geometry. With GRASP_PIXEL, ACTION (B, 5)'s executed (alpha, beta) turn with
    the scene too (a grasp transition, augmented as the paper does online); its x, y, z stay as
    executed, since the losses read the grasp's cell (GRASP_PIXEL), not its metric position. Other keys
    pass through unchanged.

    `config` supplies `augment_max_rotation` [rad], `augment_max_translation` [cells] and
    `augment_color_jitter` (any missing field takes this module's default).
    """
    if OBS_HEIGHT not in batch:
        raise KeyError(f"augment_dense_batch needs {OBS_HEIGHT!r} in the batch, got keys {sorted(batch)}")
    height_map = batch[OBS_HEIGHT]
    if height_map.ndim != 4 or height_map.shape[1] != 1:
        raise ValueError(f"{OBS_HEIGHT} must be (B, 1, H, W), got {tuple(height_map.shape)}")
    B, _, H, W = height_map.shape
    expected = {
        OBS_COLOR: (B, 3, H, W), OBS_MASK: (B, 1, H, W), TARGET_Q: (B, H, W),
        TARGET_ACTION: (B, 2, H, W), GRASP_PIXEL: (B, 2), ACTION: (B, 5),
    }
    for key, shape in expected.items():
        if key in batch and tuple(batch[key].shape) != shape:
            raise ValueError(f"{key} must be {shape} to match {OBS_HEIGHT} {tuple(height_map.shape)}, got {tuple(batch[key].shape)}")

    device = height_map.device
    theta, shift = _motions(config, B, generator, device)
    out = dict(batch)
    if GRASP_PIXEL in batch:
        moved = transform_pixels(batch[GRASP_PIXEL], theta, shift, H, W)
        inside = (moved[:, 0] >= 0) & (moved[:, 0] < H) & (moved[:, 1] >= 0) & (moved[:, 1] < W)
        theta, shift = torch.where(inside, theta, 0.0), torch.where(inside[:, None], shift, 0.0)
        out[GRASP_PIXEL] = torch.where(inside[:, None], moved, batch[GRASP_PIXEL].float()).to(batch[GRASP_PIXEL].dtype)
        if ACTION in batch:
            executed = batch[ACTION].float()
            alpha, beta = rotate_tilt_angles(executed[:, 3], executed[:, 4], theta)
            out[ACTION] = torch.cat([executed[:, :3], alpha[:, None], beta[:, None]], dim=1).to(batch[ACTION].dtype)
    grid = _sampling_grid(theta, shift, H, W)

    valid = batch[OBS_MASK].float() if OBS_MASK in batch else (height_map > 0).float()
    new_valid = _warp(valid, grid, "nearest")
    weight = _warp(valid, grid, "bilinear")
    smooth_height = _warp(height_map * valid, grid, "bilinear") / weight.clamp_min(1e-6)
    out[OBS_HEIGHT] = torch.where(new_valid > 0.5, smooth_height, torch.zeros_like(smooth_height))
    if OBS_MASK in batch:
        out[OBS_MASK] = new_valid.to(batch[OBS_MASK].dtype)
    if OBS_COLOR in batch:
        color = _warp(batch[OBS_COLOR].float(), grid, "bilinear")
        color = color_jitter(color, _param(config, "augment_color_jitter", DEFAULT_COLOR_JITTER), generator)
        out[OBS_COLOR] = color.to(batch[OBS_COLOR].dtype)
    if TARGET_Q in batch:
        out[TARGET_Q] = _warp(batch[TARGET_Q][:, None].float(), grid, "nearest")[:, 0].to(batch[TARGET_Q].dtype)
    if TARGET_ACTION in batch:
        angles = _warp(batch[TARGET_ACTION].float(), grid, "nearest")
        alpha, beta = rotate_tilt_angles(angles[:, 0], angles[:, 1], theta)
        out[TARGET_ACTION] = torch.stack([alpha, beta], dim=1).to(batch[TARGET_ACTION].dtype)
    return out


def crop_dense_batch(
    batch: dict[str, torch.Tensor], size: tuple[int, int], margin: int = 0, config=None, augment: bool = True,
    generator: torch.Generator | None = None,
) -> dict[str, torch.Tensor]:
    """One random (rows, cols) = `size` window per sample of a dense batch, with the augmentation
    of `augment_dense_batch` when `augment`: the same result as augmenting the whole maps and then
    cropping, but only the window is ever resampled, so the cost follows the window, not the map.

    The inputs (OBS_COLOR, OBS_HEIGHT, OBS_MASK; sanitised, (B, C, H, W)) come back `margin` cells
    larger on every side (cells beyond the map invalid, as a map border is), so that the normals
    computed from them are exact inside the window; the targets (TARGET_Q, TARGET_ACTION) come back
    at the window's size, and CROP_ORIGIN gives where each window lies. Contrast jitter keeps the whole image's mean gray
    (estimated on every fourth row and column of the augmented map), not the window's."""
    height_map = batch[OBS_HEIGHT]
    B, _, H, W = height_map.shape
    h, w = (int(v) for v in size)
    if not (0 < h <= H and 0 < w <= W) or margin < 0:
        raise ValueError(f"crop size {size} must fit the {H}x{W} maps (and margin {margin} be >= 0)")
    device = height_map.device
    top = torch.randint(0, H - h + 1, (B,), generator=generator).to(device)
    left = torch.randint(0, W - w + 1, (B,), generator=generator).to(device)
    m = int(margin)
    out = {**batch, CROP_ORIGIN: torch.stack([top, left], dim=1)}
    rows = top[:, None] + torch.arange(-m, h + m, device=device)  # (B, h + 2m)
    cols = left[:, None] + torch.arange(-m, w + m, device=device)
    if augment:
        theta, shift = _motions(config, B, generator, device)
        grid = _sampling_grid(theta, shift, H, W, rows, cols)
        inner = grid[:, m:m + h, m:m + w]
        valid = batch[OBS_MASK].float()
        new_valid = _warp(valid, grid, "nearest")
        smooth_height = _warp(height_map * valid, grid, "bilinear") / _warp(valid, grid, "bilinear").clamp_min(1e-6)
        out[OBS_HEIGHT] = torch.where(new_valid > 0.5, smooth_height, torch.zeros_like(smooth_height))
        out[OBS_MASK] = new_valid
        step = 4
        coarse = _sampling_grid(theta, shift, H, W, torch.arange(0, H, step, device=device).expand(B, -1),
                                torch.arange(0, W, step, device=device).expand(B, -1))
        image_gray_mean = _gray(_warp(batch[OBS_COLOR].float(), coarse, "bilinear")).mean(dim=(1, 2, 3))
        color = _warp(batch[OBS_COLOR].float(), grid, "bilinear")
        out[OBS_COLOR] = color_jitter(color, _param(config, "augment_color_jitter", DEFAULT_COLOR_JITTER), generator,
                                      image_gray_mean)
        out[TARGET_Q] = _warp(batch[TARGET_Q][:, None].float(), inner, "nearest")[:, 0]
        angles = _warp(batch[TARGET_ACTION].float(), inner, "nearest")
        alpha, beta = rotate_tilt_angles(angles[:, 0], angles[:, 1], theta)
        out[TARGET_ACTION] = torch.stack([alpha, beta], dim=1)
        return out
    b = torch.arange(B, device=device)[:, None, None]

    def window(x: torch.Tensor, pad: int) -> torch.Tensor:  # (B, C, H, W) -> (B, C, h + 2 pad, w + 2 pad)
        x = F.pad(x, (pad, pad, pad, pad)) if pad else x
        r = (rows[:, m - pad:m + h + pad] + pad)[:, :, None]
        c = (cols[:, m - pad:m + w + pad] + pad)[:, None, :]
        return x[b, :, r, c].permute(0, 3, 1, 2)

    for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK):
        out[key] = window(batch[key].float(), m)
    out[TARGET_Q] = window(batch[TARGET_Q][:, None].float(), 0)[:, 0]
    out[TARGET_ACTION] = window(batch[TARGET_ACTION].float(), 0)
    return out
