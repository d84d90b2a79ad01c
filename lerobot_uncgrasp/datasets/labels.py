"""Heuristic grasp labels: the paper's "approximated ground truth" for offline pretraining.

Objects are found by background subtraction against the empty bin; at each object cell the target
Q grows with the flatness of the surface under the cup (the inverse standard deviation of the
normals in a cup-sized disc), and the target action approaches along the negative normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from lerobot_uncgrasp.cell.workspace import WorkspaceGrid, angles_from_normals
from lerobot_uncgrasp.constants import OBS_COLOR
from lerobot_uncgrasp.perception import TopDownMaps, largest_neighbour_step, normals_from_height

TOP_REFERENCE_HEIGHT = 0.15  # [m] the bin's depth: `LabelConfig.top_weight` leaves Q as it is at this height


@dataclass
class LabelConfig:
    """How the heuristic targets are made (lengths in metres, angles in radians)."""

    object_min_height: float = 0.004  # above the empty bin: what counts as an object
    cup_diameter: float = 0.03  # the disc over which normals must agree (the cell's cup)
    normal_std_scale: float = 0.1  # Q = s / (s + std): 1 on a plane, 0.5 where std == s
    normal_smoothing: int = 1  # slope-averaging radius [cells] for the normals
    max_tilt: float | None = 0.6  # Q = 0 where the approach would tilt more (None = no limit)
    # > 0 [m]: Q also falls with the distance d from the centre of the surface under the cup, by
    # 1 / (1 + (d / lever_scale)^2): a lift far out on an object tears it off by the moment of its weight
    # (what the twin's tear-offs are, docs/results/failure_memory). A surface is a connected region of object
    # cells with no height step above `surface_step` [m] and no colour step above `surface_color_step` (of 255,
    # in any channel) between neighbours: in a pile, heights alone join touching objects into one surface.
    # Measured worse as a policy: 0.03 / 0.06 m held 48.3 / 51.0 in 100 grasps against the paper's labels' 53.1 on the
    # validation bins, with more tear-offs (docs/results/failure_memory). None: the paper's labels.
    lever_scale: float | None = None
    surface_step: float = 0.008
    surface_color_step: float = 30.0
    # The twin's seal test (sim/suction.py) on the height map, at `rim_points` points of the cup's rim around the
    # cell, the approach taken straight down: Q = 0 where a rim point lies more than `rim_max_drop` [m] below the
    # highest of them and the centre (the lip overhangs an edge: the cell's cup reaches 13 mm, 0.65 of its 20 mm
    # bellows), where one has no valid depth or lies off the map, or where the rim points lie farther than
    # `rim_max_planarity` [m] from their best-fit plane (the lip cannot stretch; the twin tolerates 2.6 mm).
    # The paper's labels see neither: a disc half on a block's top and half on the floor has upright normals on both.
    # None: no such check.
    rim_max_drop: float | None = None
    rim_max_planarity: float | None = None
    rim_points: int = 16
    # > 0 [1/m]: Q also grows with the cell's height h above the empty bin, by (1 + top_weight * h) / (1 + top_weight
    # * TOP_REFERENCE_HEIGHT), clipped to 1: an object on top of the pile carries nothing else, where one under others
    # tears off (docs/results/block_geometry: of the labels' block grasps that seal under capacity, 40 in 100 hold when
    # something rests on the block, 74 in 100 when nothing does). Measured worse as a policy: 5 / 10 held 50.3 / 45.4
    # in 100 grasps on the validation bins against the paper's labels' 53.1. None: the paper's labels.
    top_weight: float | None = None

    def __post_init__(self):
        if self.cup_diameter <= 0 or self.normal_std_scale <= 0 or self.object_min_height < 0:
            raise ValueError(f"Bad label config: {self}")
        if (self.lever_scale is not None and not self.lever_scale > 0) or not self.surface_step > 0 \
                or not self.surface_color_step > 0:
            raise ValueError(f"lever_scale must be None or > 0, surface_step > 0 [m] and surface_color_step > 0: {self}")
        for name in ("rim_max_drop", "rim_max_planarity"):
            if getattr(self, name) is not None and not getattr(self, name) > 0:
                raise ValueError(f"{name} must be None or > 0 [m], got {getattr(self, name)}")
        if self.top_weight is not None and not self.top_weight > 0:
            raise ValueError(f"top_weight must be None or > 0 [1/m], got {self.top_weight}")
        if self.rim_points < 3:
            raise ValueError(f"rim_points must be at least 3, got {self.rim_points}")


@dataclass
class GraspLabels:
    """Dense targets of one scene: q (H, W) in [0, 1], action (2, H, W) = alpha, beta [rad], mask
    (H, W) 1 where the targets are defined (valid depth), objects (H, W) bool. All float32 but objects."""

    q: np.ndarray
    action: np.ndarray
    mask: np.ndarray
    objects: np.ndarray


def disc_kernel(radius_cells: float, dtype=torch.float32) -> torch.Tensor:
    """(1, 1, k, k) 0/1 disc of the given radius in cells (at least the centre cell)."""
    r = max(0, math.floor(radius_cells))
    ax = torch.arange(-r, r + 1, dtype=dtype)
    disc = (ax[:, None] ** 2 + ax[None] ** 2 <= radius_cells**2 + 1e-6).to(dtype)
    return disc[None, None]


def height_above_bin(height: torch.Tensor, background: torch.Tensor | None) -> torch.Tensor:
    """(B, 1, H, W) height [m] above the empty bin (B or 1, 1, H, W). Where the empty bin itself was not seen (or
    none is given), the flat floor z = 0 stands in."""
    if background is None:
        return height
    return height - torch.nan_to_num(background.to(height), nan=0.0)


def object_mask(height: torch.Tensor, mask: torch.Tensor, background: torch.Tensor | None, min_height: float) -> torch.Tensor:
    """Background subtraction (B, 1, H, W) bool: valid cells at least `min_height` above the empty
    bin (`height_above_bin`)."""
    return (mask > 0.5) & (height_above_bin(height, background) >= min_height)


def surface_centre_distance(height: torch.Tensor, objects: torch.Tensor, cell_size: float, step: float,
                            color: torch.Tensor | None = None, color_step: float | None = None) -> torch.Tensor:
    """(B, 1, H, W) distance [m] from each object cell to the centroid of its surface, inf elsewhere. A surface is
    a 4-connected region of object cells none of which has a neighbour more than `step` [m] higher or lower (nor,
    with color (B, 3, H, W) in 0-255, more than `color_step` apart in a channel): the cells at a step (an
    object's rim, where two objects touch) separate surfaces and belong to none."""
    from scipy import ndimage

    flat = largest_neighbour_step(height) <= step
    if color is not None:
        flat = flat & (largest_neighbour_step(color.to(height)) <= color_step)
    interior = (objects[:, 0] & flat).cpu().numpy()
    distance = np.full(interior.shape, np.inf, dtype=np.float32)
    rows, cols = np.indices(interior.shape[1:])
    for b, cells in enumerate(interior):
        segments, count = ndimage.label(cells)
        if count == 0:
            continue
        index = np.arange(1, count + 1)
        size = ndimage.sum_labels(cells, segments, index)
        centre_r = ndimage.sum_labels(rows, segments, index) / size
        centre_c = ndimage.sum_labels(cols, segments, index) / size
        inside = segments > 0
        seg = segments[inside] - 1
        distance[b][inside] = np.hypot(rows[inside] - centre_r[seg], cols[inside] - centre_c[seg]) * cell_size
    return torch.from_numpy(distance).to(height)[:, None]


def rim_geometry(height: torch.Tensor, valid: torch.Tensor, radius_cells: float, points: int
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """What the cup's lip meets around each cell, from heights and validity (B, 1, H, W): the largest drop [m] of
    a rim point below the highest of the rim points and the centre, and the rim points' largest distance [m] from
    their least-squares plane; both (B, 1, H, W), inf where a rim point has no valid depth or lies off the map.
    The rim points are the `points` cells nearest a circle of `radius_cells` around the cell."""
    angles = torch.arange(points, dtype=torch.float64) * (2 * math.pi / points)
    offsets = torch.stack([torch.sin(angles), torch.cos(angles)], 1).mul(radius_cells).round().long()  # (P, 2) rows, cols
    pad = int(offsets.abs().max())
    H, W = height.shape[-2:]
    known = torch.where(valid > 0.5, height, torch.full_like(height, math.nan))
    padded = F.pad(known, (pad, pad, pad, pad), value=math.nan)
    rim = torch.cat([padded[..., pad + dr:pad + dr + H, pad + dc:pad + dc + W] for dr, dc in offsets.tolist()], 1)
    top = torch.maximum(rim.amax(dim=1, keepdim=True), known)
    drop = top - rim.amin(dim=1, keepdim=True)
    # The offsets are fixed, so the plane h = a + b * dr + c * dc is a projection: residual = rim - rim @ P.
    design = torch.cat([torch.ones(points, 1, dtype=torch.float64), offsets.double()], 1)  # (P, 3)
    hat = (design @ torch.linalg.pinv(design)).to(height)  # (P, P)
    residual = rim - torch.einsum("pq,bqhw->bphw", hat, rim)
    planarity = residual.abs().amax(dim=1, keepdim=True)
    unknown = torch.isnan(rim).any(dim=1, keepdim=True) | torch.isnan(known)
    inf = torch.full_like(drop, math.inf)
    return torch.where(unknown, inf, drop), torch.where(unknown, inf, planarity)


def heuristic_targets(
    height: torch.Tensor,
    mask: torch.Tensor,
    cell_size: float,
    background: torch.Tensor | None = None,
    config: LabelConfig | None = None,
    color: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Dense targets for a batch: height, mask (B, 1, H, W), optional empty-bin heights (B or 1, 1, H, W) and
    color (B, 3, H, W) in 0-255 (used by `lever_scale` only).

    Returns q (B, H, W) in [0, 1], action (B, 2, H, W) as (alpha, beta), mask (B, H, W) float 0/1
    (the valid cells: off-object cells are defined targets with Q = 0) and objects (B, H, W) bool.
    Q = s / (s + std) * f, where std is the spread sqrt(1 - |mean n|^2) of the unit normals over the
    valid cells of a cup-sized disc, f the fraction of that disc with valid depth (a cup over holes
    is a gamble), and Q = 0 off objects, at invalid cells and beyond `max_tilt`. With `lever_scale`, Q is
    also divided by 1 + (d / lever_scale)^2, d the distance to the centre of the cell's surface
    (`surface_centre_distance`), and is 0 on the step cells between surfaces. With `rim_max_drop` /
    `rim_max_planarity`, Q = 0 where the cup's rim would not seal (`rim_geometry`). With `top_weight`, Q grows with
    the height above the empty bin (the top of the pile first).
    """
    config = config or LabelConfig()
    if height.ndim != 4 or height.shape[1] != 1 or mask.shape != height.shape:
        raise ValueError(f"height and mask must both be (B, 1, H, W), got {tuple(height.shape)} and {tuple(mask.shape)}")
    if background is not None and (background.ndim != 4 or background.shape[-2:] != height.shape[-2:]):
        raise ValueError(f"background must be (B or 1, 1, H, W) like height {tuple(height.shape)}, got {tuple(background.shape)}")
    valid = (mask > 0.5).to(height.dtype)
    normals = normals_from_height(height, valid, cell_size, smoothing=config.normal_smoothing)
    kernel = disc_kernel(config.cup_diameter / 2 / cell_size, height.dtype).to(height.device)
    pad = kernel.shape[-1] // 2
    count = F.conv2d(valid, kernel, padding=pad)
    mean_normal = F.conv2d(normals * valid, kernel.expand(3, 1, -1, -1).contiguous(), padding=pad, groups=3)
    mean_normal = mean_normal / count.clamp_min(1.0)
    spread = (1.0 - (mean_normal**2).sum(1, keepdim=True)).clamp_min(0.0).sqrt()
    valid_fraction = count / kernel.sum()
    q = config.normal_std_scale / (config.normal_std_scale + spread) * valid_fraction
    objects = object_mask(height, valid, background, config.object_min_height)
    alpha, beta = angles_from_normals(normals.permute(0, 2, 3, 1))
    keep = objects
    if config.max_tilt is not None:
        tilt = torch.acos(normals[:, 2:3].clamp(-1.0, 1.0))
        keep = keep & (tilt <= config.max_tilt)
    if config.lever_scale is not None:
        distance = surface_centre_distance(height, objects, cell_size, config.surface_step, color,
                                           config.surface_color_step)
        q = q / (1.0 + (distance / config.lever_scale) ** 2)
        keep = keep & torch.isfinite(distance)
    if config.rim_max_drop is not None or config.rim_max_planarity is not None:
        drop, planarity = rim_geometry(height, valid, config.cup_diameter / 2 / cell_size, config.rim_points)
        if config.rim_max_drop is not None:
            keep = keep & (drop <= config.rim_max_drop)
        if config.rim_max_planarity is not None:
            keep = keep & (planarity <= config.rim_max_planarity)
    if config.top_weight is not None:
        rise = height_above_bin(height, background).clamp_min(0.0)
        q = q * (1.0 + config.top_weight * rise) / (1.0 + config.top_weight * TOP_REFERENCE_HEIGHT)
    q = torch.where(keep, q, torch.zeros_like(q)).clamp(0.0, 1.0)
    return {
        "q": q[:, 0],
        "action": torch.stack([alpha, beta], dim=1),
        "mask": valid[:, 0],
        "objects": objects[:, 0],
    }


def heuristic_labels(
    maps: TopDownMaps, cell_size: float, background: np.ndarray | None = None, config: LabelConfig | None = None
) -> GraspLabels:
    """`heuristic_targets` for one scene's top-down maps; background (H, W) empty-bin heights [m] or None."""
    height = torch.from_numpy(np.ascontiguousarray(maps.height, dtype=np.float32))[None, None]
    mask = torch.from_numpy(maps.mask.astype(np.float32))[None, None]
    bg = None if background is None else torch.from_numpy(np.asarray(background, dtype=np.float32))[None, None]
    color = None  # only the lever term reads it
    if config is not None and config.lever_scale is not None:
        color = torch.tensor(maps.policy_arrays()[OBS_COLOR], dtype=torch.float32)[None]  # (1, 3, H, W), 0-255
    t = heuristic_targets(height, mask, cell_size, bg, config, color)
    return GraspLabels(
        q=t["q"][0].numpy().astype(np.float32),
        action=t["action"][0].numpy().astype(np.float32),
        mask=t["mask"][0].numpy().astype(np.float32),
        objects=t["objects"][0].numpy(),
    )


def best_label_grasp(labels: GraspLabels, maps: TopDownMaps, grid: WorkspaceGrid) -> tuple[np.ndarray, tuple[int, int]]:
    """The grasp the labels rate best: action (5,) = x, y, z [m, base frame], alpha, beta, and its
    (row, col). On a scene without objects, the centre cell with a straight-down approach."""
    if labels.q.shape != grid.shape:
        raise ValueError(f"Labels of shape {labels.q.shape} on a grid of {grid.shape}")
    if labels.q.max() > 0:
        row, col = np.unravel_index(int(np.argmax(labels.q)), labels.q.shape)
        alpha, beta = labels.action[:, row, col]
    else:
        row, col = grid.height // 2, grid.width // 2
        alpha = beta = 0.0
    x, y = grid.pixel_to_xy(row, col)
    z = grid.floor_z + float(maps.height[row, col])
    return np.array([x, y, z, alpha, beta], dtype=np.float32), (int(row), int(col))
