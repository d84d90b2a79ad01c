"""Surface normals from a height map, robust at invalid cells."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _masked_box_blur(height: torch.Tensor, mask: torch.Tensor, radius: int) -> torch.Tensor:
    k = 2 * radius + 1
    weight = torch.ones(1, 1, k, k, dtype=height.dtype, device=height.device)
    num = F.conv2d(height * mask, weight, padding=radius)
    den = F.conv2d(mask, weight, padding=radius)
    return torch.where(mask > 0, num / den.clamp_min(1e-6), height)


def normals_from_height(
    height: torch.Tensor, mask: torch.Tensor, cell_size: float, smoothing: int = 1
) -> torch.Tensor:
    """Outward unit normals (B, 3, H, W) in the base frame from heights (B, 1, H, W) in metres.

    Central differences over valid neighbours only: a side whose neighbour is invalid (or off the
    grid) drops out, and with no valid neighbour along an axis that slope is 0. Invalid cells get
    (0, 0, 1); callers must keep honouring the mask. `smoothing` is the radius of a masked box blur
    applied first (0 = none), since stereo depth noise would otherwise dominate the normals.
    """
    if height.ndim != 4 or height.shape[1] != 1 or mask.shape != height.shape:
        raise ValueError(f"height and mask must both be (B, 1, H, W), got {tuple(height.shape)} and {tuple(mask.shape)}")
    mask = (mask > 0.5).to(height.dtype)
    h = torch.nan_to_num(height) * mask
    if smoothing > 0:
        h = _masked_box_blur(h, mask, smoothing)
    hp = F.pad(h, (1, 1, 1, 1))
    mp = F.pad(mask, (1, 1, 1, 1))

    def slope(prev_h, next_h, prev_m, next_m):
        fwd = (next_h - h) * next_m
        bwd = (h - prev_h) * prev_m
        n = next_m + prev_m
        return (fwd + bwd) / n.clamp_min(1.0) / cell_size

    # Columns run along +x; rows run along -y (row 0 is the +y edge).
    dh_dx = slope(hp[..., 1:-1, :-2], hp[..., 1:-1, 2:], mp[..., 1:-1, :-2], mp[..., 1:-1, 2:])
    dh_drow = slope(hp[..., :-2, 1:-1], hp[..., 2:, 1:-1], mp[..., :-2, 1:-1], mp[..., 2:, 1:-1])
    dh_dy = -dh_drow
    n = torch.cat([-dh_dx, -dh_dy, torch.ones_like(h)], dim=1)
    n = n / n.norm(dim=1, keepdim=True)
    up = torch.zeros_like(n)
    up[:, 2] = 1.0
    return torch.where(mask > 0, n, up)
