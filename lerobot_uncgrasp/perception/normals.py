"""Surface normals from a height map, robust at invalid cells."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _masked_box_mean(value: torch.Tensor, weight: torch.Tensor, radius: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean of `value` over the (2r+1)^2 window, counting only cells with weight 1; and the count."""
    k = 2 * radius + 1
    kernel = torch.ones(1, 1, k, k, dtype=value.dtype, device=value.device)
    num = F.conv2d(value * weight, kernel, padding=radius)
    den = F.conv2d(weight, kernel, padding=radius)
    return num / den.clamp_min(1e-6), den


def _axis_slope(h, m, dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """d h / d index along `dim` (-1 columns, -2 rows) from valid neighbours only, and whether any
    neighbour along that axis was valid. Central difference where both are, one-sided otherwise."""
    pad = (1, 1, 0, 0) if dim == -1 else (0, 0, 1, 1)
    hp, mp = F.pad(h, pad), F.pad(m, pad)
    n = h.shape[dim]
    prev_h, next_h = hp.narrow(dim, 0, n), hp.narrow(dim, 2, n)
    prev_m, next_m = mp.narrow(dim, 0, n), mp.narrow(dim, 2, n)
    count = prev_m + next_m
    slope = ((next_h - h) * next_m + (h - prev_h) * prev_m) / count.clamp_min(1.0)
    return slope, (count > 0).to(h.dtype) * m


def normals_radius(smoothing: int) -> int:
    """How far (in cells) `normals_from_height` reads around a cell: the neighbours of the slopes
    (1) and the smoothing window over them (`smoothing`)."""
    return 1 + max(int(smoothing), 0)


def normals_from_height(
    height: torch.Tensor, mask: torch.Tensor, cell_size: float, smoothing: int = 1
) -> torch.Tensor:
    """Outward unit normals (B, 3, H, W) in the base frame from heights (B, 1, H, W) in metres.

    Slopes come from differences between valid neighbours only: a side whose neighbour is invalid
    (or off the grid) drops out, and with no valid neighbour along an axis that slope is 0. Values
    at invalid cells (NaN included) are never read. Invalid cells get (0, 0, 1); callers must keep
    honouring the mask. `smoothing` is the radius of a window over which the slopes are averaged
    (valid slopes only, 0 = none): stereo depth noise would otherwise dominate the normals, and
    averaging slopes rather than heights keeps a plane exact up to the grid's border.
    """
    if height.ndim != 4 or height.shape[1] != 1 or mask.shape != height.shape:
        raise ValueError(f"height and mask must both be (B, 1, H, W), got {tuple(height.shape)} and {tuple(mask.shape)}")
    if cell_size <= 0:
        raise ValueError(f"cell_size must be positive, got {cell_size}")
    mask = (mask > 0.5).to(height.dtype)
    h = torch.where(mask > 0, torch.nan_to_num(height), torch.zeros_like(height))
    # Columns run along +x; rows run along -y (row 0 is the +y edge).
    dh_dcol, has_col = _axis_slope(h, mask, -1)
    dh_drow, has_row = _axis_slope(h, mask, -2)
    if smoothing > 0:
        dh_dcol, n_col = _masked_box_mean(dh_dcol, has_col, smoothing)
        dh_drow, n_row = _masked_box_mean(dh_drow, has_row, smoothing)
        dh_dcol, dh_drow = dh_dcol * (n_col > 0), dh_drow * (n_row > 0)
    dh_dx = dh_dcol / cell_size
    dh_dy = -dh_drow / cell_size
    # |(-dh_dx, -dh_dy, 1)| in closed form: a norm over the channel axis of a (B, 3, H, W) map is
    # a slow strided reduction on CPU (5 % of a learner step at 96 x 128).
    inv = torch.rsqrt(dh_dx.square() + dh_dy.square() + 1.0)
    n = torch.cat([-dh_dx * inv, -dh_dy * inv, inv], dim=1)
    up = torch.zeros_like(n)
    up[:, 2] = 1.0
    return torch.where(mask > 0, n, up)
