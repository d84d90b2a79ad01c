"""Depth image -> point cloud in the base frame -> orthographic top-down maps on the workspace grid."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from lerobot_uncgrasp.cell.spec import CameraSpec
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid
from lerobot_uncgrasp.constants import ENV_HEIGHT, ENV_MASK, OBS_COLOR, OBS_HEIGHT, OBS_MASK

COLOR_LEVELS = 255.0  # a uint8 colour channel's full scale


def color_to_unit(color: torch.Tensor) -> torch.Tensor:
    """Colour as the policy reads it, float in [0, 1]: uint8 levels are divided by COLOR_LEVELS, a
    float colour is taken as already scaled. The one place the maps' colour is scaled."""
    if color.dtype == torch.uint8:
        return color.float().div_(COLOR_LEVELS)
    return color.float()


@dataclass
class TopDownMaps:
    """Top-down maps of one scene. color (H, W, 3) uint8, height (H, W) float32 metres above the
    floor (0 where invalid), mask (H, W) bool: True where at least one valid depth point fell.

    Treated as immutable: `policy_arrays()` converts them into the policy's layout once and keeps
    the result (it travels with the maps when they are pickled, e.g. to the online replay)."""

    color: np.ndarray
    height: np.ndarray
    mask: np.ndarray
    _policy_layout: dict[str, np.ndarray] | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        H, W = self.height.shape
        if self.color.shape != (H, W, 3) or self.mask.shape != (H, W):
            raise ValueError(
                f"Inconsistent top-down maps: color {self.color.shape}, height {self.height.shape}, mask {self.mask.shape}"
            )

    def policy_arrays(self) -> dict[str, np.ndarray]:
        """The maps in the policy's layout (`to_policy_layout`), converted on the first call only and
        shared, read-only, by every later caller."""
        if self._policy_layout is None:
            self._policy_layout = to_policy_layout(self)
        return self._policy_layout

    def to_policy_batch(self, device: str | torch.device = "cpu") -> dict[str, torch.Tensor]:
        """A batch of one, in the policy's feature keys and layouts (see constants.py): color
        (1, 3, H, W) float in [0, 1], height and mask (1, 1, H, W); fresh tensors (the arrays of
        `policy_arrays()` stay untouched)."""
        arrays = self.policy_arrays()
        return {
            OBS_COLOR: color_to_unit(torch.tensor(arrays[OBS_COLOR])[None]).to(device),
            OBS_HEIGHT: torch.tensor(arrays[OBS_HEIGHT])[None].to(device),
            OBS_MASK: torch.tensor(arrays[OBS_MASK])[None].to(device),
        }

    def to_env_observation(self) -> dict:
        """The grasp envs' observation: `{"pixels": {"color": (H, W, 3) uint8}, "height": (1, H, W)
        float32, "valid_mask": (1, H, W) float32}` (fresh arrays; see `constants.ENV_HEIGHT`)."""
        return {
            "pixels": {"color": self.color.copy()},
            ENV_HEIGHT: self.height[None].astype(np.float32),
            ENV_MASK: self.mask[None].astype(np.float32),
        }


def to_policy_layout(maps: TopDownMaps) -> dict[str, np.ndarray]:
    """The one conversion of top-down maps into the policy's layout (constants.py): color (3, H, W)
    uint8 (scaled to [0, 1] only as the policy reads it, `color_to_unit`), height and mask
    (1, H, W) float32; read-only copies. Call `maps.policy_arrays()`, which does this once per maps."""
    layout = {
        OBS_COLOR: np.ascontiguousarray(np.asarray(maps.color, dtype=np.uint8).transpose(2, 0, 1)),
        OBS_HEIGHT: np.asarray(maps.height, dtype=np.float32).reshape(1, *maps.height.shape).copy(),
        OBS_MASK: np.asarray(maps.mask, dtype=np.float32).reshape(1, *maps.mask.shape).copy(),
    }
    for array in layout.values():
        array.flags.writeable = False
    return layout


_RAY_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
_PIXEL_BITS = 24  # a frame may hold up to 2**24 pixels (16.7 MP)
_HEIGHT_QUANTUM = 1e-5  # metres: resolution of the height key that ranks points within a cell


def _camera_key(camera: CameraSpec) -> tuple:
    return (camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy, np.asarray(camera.T_base_camera).tobytes())


def camera_rays(camera: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel rays in the base frame for a unit depth: (3, h*w) float32 directions and the (3,)
    camera origin, so pixel i at depth z sees origin + z * directions[:, i]. Cached per camera."""
    key = _camera_key(camera)
    if key not in _RAY_CACHE:
        v, u = np.divmod(np.arange(camera.width * camera.height), camera.width)
        rays_cam = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones(u.shape)])
        T = np.asarray(camera.T_base_camera, dtype=np.float64)
        if len(_RAY_CACHE) > 8:
            _RAY_CACHE.clear()
        _RAY_CACHE[key] = ((T[:3, :3] @ rays_cam).astype(np.float32), T[:3, 3].astype(np.float32))
    return _RAY_CACHE[key]


def _check_depth(depth: np.ndarray, camera: CameraSpec) -> np.ndarray:
    if depth.ndim != 2 or depth.shape != (camera.height, camera.width):
        raise ValueError(f"Depth image of shape {depth.shape}, the camera has {(camera.height, camera.width)}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise TypeError(f"Depth must be float metres, got dtype {depth.dtype} (convert millimetre uint16 frames with depth * 1e-3)")
    return depth.astype(np.float32, copy=False).ravel()


def valid_depth(depth: np.ndarray, camera: CameraSpec) -> np.ndarray:
    """Bool mask of depth values the camera trusts: finite and within [depth_min, depth_max]."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth >= camera.depth_min) & (depth <= camera.depth_max)


def depth_to_points(depth: np.ndarray, camera: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image (h, w) in metres (0 or NaN = no depth) to base-frame points.

    Returns points (M, 3) of the valid pixels and their flat pixel indices (M,).
    """
    d = _check_depth(depth, camera)
    idx = np.flatnonzero(valid_depth(d, camera))
    dirs, origin = camera_rays(camera)
    return (d[idx, None] * dirs[:, idx].T + origin).astype(np.float32), idx


def project_to_grid(
    color: np.ndarray, depth: np.ndarray, camera: CameraSpec, grid: WorkspaceGrid
) -> TopDownMaps:
    """Orthographic projection of an RGB-D frame onto the grid: the highest point of each cell wins.

    color (h, w, 3) uint8 aligned with depth (h, w) metres. Cells no valid point falls in stay
    invalid (mask False, height 0, color 0): nothing is filled in here.
    """
    if color.ndim != 3 or color.shape[2] != 3 or color.shape[:2] != depth.shape:
        raise ValueError(f"Color {color.shape} and depth {depth.shape} must be aligned (h, w, 3) and (h, w)")
    d = _check_depth(depth, camera)
    if d.size >= 2**_PIXEL_BITS:
        raise ValueError(f"Frames of more than {2**_PIXEL_BITS} pixels are not supported, got {d.size}")
    dirs, origin = camera_rays(camera)
    H, W = grid.shape
    s = grid.cell_size
    with np.errstate(invalid="ignore"):
        x = d * dirs[0] + origin[0]
        y = d * dirs[1] + origin[1]
        col = np.floor((x - grid.x_min) / s)
        row = np.floor((grid.y_max - y) / s)
        keep = valid_depth(d, camera) & (col >= 0) & (col < W) & (row >= 0) & (row < H)
    pix = np.flatnonzero(keep)
    cell = row[pix].astype(np.int64) * W + col[pix].astype(np.int64)
    z = d[pix] * dirs[2, pix] + (origin[2] - grid.floor_z)
    # One scatter-max ranks points by height and remembers the winner: key = height bits | pixel.
    z_key = np.round((z.astype(np.float64) + 1000.0) / _HEIGHT_QUANTUM).astype(np.int64)
    best = np.full(H * W, -1, dtype=np.int64)
    np.maximum.at(best, cell, (z_key << _PIXEL_BITS) | pix)
    mask = best >= 0
    winner = best[mask] & ((1 << _PIXEL_BITS) - 1)
    height = np.zeros(H * W, dtype=np.float32)
    height[mask] = d[winner] * dirs[2, winner] + (origin[2] - grid.floor_z)
    rgb = np.zeros((H * W, 3), dtype=np.uint8)
    rgb[mask] = color.reshape(-1, 3)[winner]
    return TopDownMaps(color=rgb.reshape(H, W, 3), height=height.reshape(H, W), mask=mask.reshape(H, W))
