"""Depth image -> point cloud in the base frame -> orthographic top-down maps on the workspace grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from lerobot_uncgrasp.cell import CameraSpec
from lerobot_uncgrasp.constants import OBS_COLOR, OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.workspace import WorkspaceGrid


@dataclass
class TopDownMaps:
    """Top-down maps of one scene. color (H, W, 3) uint8, height (H, W) float32 metres above the
    floor (0 where invalid), mask (H, W) bool: True where at least one valid depth point fell."""

    color: np.ndarray
    height: np.ndarray
    mask: np.ndarray

    def __post_init__(self):
        H, W = self.height.shape
        if self.color.shape != (H, W, 3) or self.mask.shape != (H, W):
            raise ValueError(
                f"Inconsistent top-down maps: color {self.color.shape}, height {self.height.shape}, mask {self.mask.shape}"
            )

    def to_policy_batch(self, device: str | torch.device = "cpu") -> dict[str, torch.Tensor]:
        """A batch of one, in the policy's feature keys and layouts (see constants.py)."""
        return {
            OBS_COLOR: torch.from_numpy(self.color).permute(2, 0, 1).float().div(255.0).unsqueeze(0).to(device),
            OBS_HEIGHT: torch.from_numpy(self.height).float()[None, None].to(device),
            OBS_MASK: torch.from_numpy(self.mask).float()[None, None].to(device),
        }

    def to_env_state(self) -> np.ndarray:
        """(2*H*W,) float32: height then mask, flattened; how the gym env carries the maps that
        LeRobot's `preprocess_observation` would otherwise drop (it keeps `environment_state`)."""
        return np.concatenate([self.height.ravel(), self.mask.ravel().astype(np.float32)]).astype(np.float32)

    @staticmethod
    def env_state_to_maps(env_state: torch.Tensor, height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Inverse of `to_env_state` on a batch (B, 2*H*W) -> height (B, 1, H, W), mask (B, 1, H, W)."""
        if env_state.shape[-1] != 2 * height * width:
            raise ValueError(f"environment_state has {env_state.shape[-1]} values, expected 2*{height}*{width}")
        maps = env_state.reshape(-1, 2, height, width)
        return maps[:, :1], maps[:, 1:]


def depth_to_points(depth: np.ndarray, camera: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image (h, w) in metres (0 or NaN = no depth) to base-frame points.

    Returns points (M, 3) of the valid pixels and their flat pixel indices (M,).
    """
    if depth.ndim != 2 or depth.shape != (camera.height, camera.width):
        raise ValueError(f"Depth image of shape {depth.shape}, the camera has {(camera.height, camera.width)}")
    d = depth.astype(np.float32, copy=False).ravel()
    valid = np.isfinite(d) & (d >= camera.depth_min) & (d <= camera.depth_max)
    idx = np.flatnonzero(valid)
    z = d[idx]
    v, u = np.divmod(idx, camera.width)
    pts_cam = np.stack([(u - camera.cx) * z / camera.fx, (v - camera.cy) * z / camera.fy, z], axis=1)
    T = camera.T_base_camera
    pts = pts_cam @ T[:3, :3].T.astype(np.float32) + T[:3, 3].astype(np.float32)
    return pts, idx


def project_to_grid(
    color: np.ndarray, depth: np.ndarray, camera: CameraSpec, grid: WorkspaceGrid
) -> TopDownMaps:
    """Orthographic projection of an RGB-D frame onto the grid: the highest point of each cell wins.

    color (h, w, 3) uint8 aligned with depth (h, w) metres. Cells no valid point falls in stay
    invalid (mask False, height 0): nothing is filled in here.
    """
    if color.shape[:2] != depth.shape or color.ndim != 3 or color.shape[2] != 3:
        raise ValueError(f"Color {color.shape} and depth {depth.shape} must be aligned (h, w, 3) and (h, w)")
    pts, pix = depth_to_points(depth, camera)
    H, W = grid.shape
    rows, cols = grid.xy_to_pixel(pts[:, 0], pts[:, 1])
    rows, cols = np.floor(rows + 0.5).astype(np.int64), np.floor(cols + 0.5).astype(np.int64)
    inside = (rows >= 0) & (rows < H) & (cols >= 0) & (cols < W)
    cell = torch.from_numpy(rows[inside] * W + cols[inside])
    z = torch.from_numpy((pts[inside, 2] - grid.floor_z).astype(np.float32))
    top = torch.full((H * W,), -torch.inf).scatter_reduce(0, cell, z, reduce="amax", include_self=True)
    mask = torch.isfinite(top)
    height = torch.where(mask, top, torch.zeros(()))
    is_top = z >= top[cell]
    rgb = torch.zeros((H * W, 3), dtype=torch.uint8)
    rgb[cell[is_top]] = torch.from_numpy(color.reshape(-1, 3)[pix[inside]][is_top.numpy()])
    return TopDownMaps(
        color=rgb.reshape(H, W, 3).numpy(),
        height=height.reshape(H, W).numpy().astype(np.float32),
        mask=mask.reshape(H, W).numpy(),
    )
