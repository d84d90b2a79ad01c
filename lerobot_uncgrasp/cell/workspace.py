"""The metric workspace grid and the grasp orientation convention.

Everything that turns a pixel into a pose, or a surface normal into the cup's tilt, goes through
this module, so the policy, the twin, the real cell and the label generator always agree.

Grid: a top-down orthographic grid of `height x width` square cells of `cell_size` metres over the
bin, in the robot base frame. Column c covers x in [x_min + c*s, x_min + (c+1)*s]; row r covers
y in [y_max - (r+1)*s, y_max - r*s] (row 0 is the +y edge, as an image seen from above with x to
the right and y up). Heights are metres above the bin floor `floor_z`.

Orientation: the action's (alpha, beta) tilt the cup; the approach direction (from the cup into
the surface) is d = R_x(alpha) @ R_y(beta) @ (0, 0, -1) = (-sin b, sin a cos b, -cos a cos b).
Approaching along the negative outward surface normal n means n = -d, hence
beta = asin(n_x), alpha = atan2(-n_y, n_z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class WorkspaceGrid:
    """A metric top-down grid over the bin, in the robot base frame (metres)."""

    x_min: float = 0.30
    x_max: float = 0.70
    y_min: float = -0.15
    y_max: float = 0.15
    floor_z: float = 0.0
    height: int = 96  # rows (H)
    width: int = 128  # columns (W)

    def __post_init__(self):
        if not (self.x_max > self.x_min and self.y_max > self.y_min):
            raise ValueError(f"Empty workspace: x [{self.x_min}, {self.x_max}], y [{self.y_min}, {self.y_max}]")
        if self.height < 1 or self.width < 1:
            raise ValueError(f"Grid size must be positive, got {self.height}x{self.width}")
        sx = (self.x_max - self.x_min) / self.width
        sy = (self.y_max - self.y_min) / self.height
        if not math.isclose(sx, sy, rel_tol=1e-6):
            raise ValueError(
                f"Grid cells must be square: x extent / width = {sx:.6f} m but y extent / height = {sy:.6f} m "
                f"(workspace {self.x_max - self.x_min:.3f} x {self.y_max - self.y_min:.3f} m, grid {self.height}x{self.width})"
            )

    @property
    def cell_size(self) -> float:
        return (self.x_max - self.x_min) / self.width

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    def pixel_to_xy(self, row, col):
        """Centre of cell (row, col) in metres; works on scalars, numpy arrays and tensors."""
        s = self.cell_size
        return self.x_min + (col + 0.5) * s, self.y_max - (row + 0.5) * s

    def xy_to_pixel(self, x, y):
        """Cell (row, col) holding the point (x, y), as floats (floor them for indices)."""
        s = self.cell_size
        return (self.y_max - y) / s - 0.5, (x - self.x_min) / s - 0.5

    def contains(self, x, y) -> bool:
        return bool(self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max)

    def resized(self, height: int, width: int) -> WorkspaceGrid:
        """The same workspace on another grid (its extent is kept, so the cells must stay square)."""
        return WorkspaceGrid(self.x_min, self.x_max, self.y_min, self.y_max, self.floor_z, height, width)


def _xp(a):
    return torch if isinstance(a, torch.Tensor) else np


def approach_from_angles(alpha, beta):
    """Unit approach direction(s) (..., 3) for tilt angles alpha, beta (same shape, radians)."""
    xp = _xp(alpha)
    sa, ca, sb, cb = xp.sin(alpha), xp.cos(alpha), xp.sin(beta), xp.cos(beta)
    return xp.stack([-sb, sa * cb, -ca * cb], -1)


def angles_from_normals(normals):
    """Tilt (alpha, beta) that approaches along -n, for outward unit normals (..., 3) with n_z > 0."""
    xp = _xp(normals)
    nx, ny, nz = normals[..., 0], normals[..., 1], normals[..., 2]
    beta = xp.arcsin(xp.clip(nx, -1.0, 1.0)) if xp is np else torch.asin(nx.clamp(-1.0, 1.0))
    alpha = xp.arctan2(-ny, nz) if xp is np else torch.atan2(-ny, nz)
    return alpha, beta


def tilt_of(alpha, beta):
    """Angle (radians) between the approach direction and straight down."""
    xp = _xp(alpha)
    c = xp.cos(alpha) * xp.cos(beta)
    return xp.arccos(xp.clip(c, -1.0, 1.0)) if xp is np else torch.acos(c.clamp(-1.0, 1.0))
