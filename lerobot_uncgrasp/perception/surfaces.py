"""Surfaces on the height map: where the height steps, and the middle of the surface under a pick."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def largest_neighbour_step(maps: torch.Tensor) -> torch.Tensor:
    """(B, H, W): the largest absolute difference, over channels and the 4 neighbours, of maps (B, C, H, W)."""
    H, W = maps.shape[-2:]
    padded = F.pad(maps, (1, 1, 1, 1), mode="replicate")
    return torch.stack([(padded[..., 1 + dr:1 + dr + H, 1 + dc:1 + dc + W] - maps).abs().amax(dim=1)
                        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))]).amax(dim=0)


def surface_centred_pixels(height: torch.Tensor, allowed: torch.Tensor, pixel: torch.Tensor, radius: float,
                           max_step: float) -> torch.Tensor:
    """(B, 2) long: each pick moved to the middle of its surface, as the twin's oracle centres its own.

    height (B, H, W) [m], allowed (B, H, W) bool (the cells a pick may move to), pixel (B, 2) long (-1: no pick,
    kept). The pick's surface is the allowed cells within `radius` cells of it, at most `max_step` [m] above or
    below it and with no 4-neighbour more than `max_step` off (a rim belongs to no surface), 4-connected to the
    pick (which always belongs to it). The pick moves to the surface cell nearest the surface's centroid: next
    to an edge the centroid lies away from it, so the cup's lip moves off the edge onto the face."""
    B, H, W = height.shape
    k = int(radius)
    size = 2 * k + 1
    step = largest_neighbour_step(height[:, None])
    inf = torch.finfo(height.dtype).max
    # Windows (B, size, size) around each pick, padded with cells that are never allowed.
    pad = (k, k, k, k)
    h = F.pad(height, pad)
    ok = F.pad(allowed & (step <= max_step), pad, value=False)
    at = pixel.clamp_min(0)
    d = torch.arange(-k, k + 1, device=height.device)
    rows = (at[:, 0, None] + k + d)[:, :, None].expand(B, size, size)
    cols = (at[:, 1, None] + k + d)[:, None, :].expand(B, size, size)
    b = torch.arange(B, device=height.device)[:, None, None]
    win_h, win_ok = h[b, rows, cols], ok[b, rows, cols]
    here = height[torch.arange(B, device=height.device), at[:, 0], at[:, 1]][:, None, None]
    disc = (d[:, None].square() + d[None, :].square() <= radius**2 + 1e-6)[None]
    surface = win_ok & disc & ((win_h - here).abs() <= max_step)
    surface[:, k, k] = True
    reached = torch.zeros_like(surface)
    reached[:, k, k] = True
    for _ in range(size * size):  # a 4-connected flood fill from the pick, at most one cell per sweep
        grown = reached.clone()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown[:, :, 1:] |= reached[:, :, :-1]
        grown[:, :, :-1] |= reached[:, :, 1:]
        grown &= surface
        if torch.equal(grown, reached):
            break
        reached = grown
    dr, dc = d[:, None].expand(size, size).to(height.dtype), d[None, :].expand(size, size).to(height.dtype)
    count = reached.flatten(1).sum(dim=1).to(height.dtype)
    mean_r = (reached * dr).flatten(1).sum(dim=1) / count
    mean_c = (reached * dc).flatten(1).sum(dim=1) / count
    distance = (dr - mean_r[:, None, None]).square() + (dc - mean_c[:, None, None]).square()
    best = torch.where(reached, distance, torch.full_like(distance, inf)).flatten(1).argmin(dim=1)
    moved = torch.stack([at[:, 0] + best // size - k, at[:, 1] + best % size - k], dim=1)
    return torch.where(pixel[:, :1] >= 0, moved, pixel)
