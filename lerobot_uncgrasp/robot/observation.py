"""The observation and action features both cell robots share (real and twin), and their conversions.

A cell observation holds the three top-down maps under the policy's keys (constants.py), laid out
as a LeRobot dataset frame stores them, plus the raw camera frames:

    observation.images.color        (H, W, 3) uint8   top-down color map
    observation.height              (1, H, W) float32 metres above the bin floor, 0 where invalid
    observation.valid_mask          (1, H, W) float32 1 where depth was valid
    observation.images.camera_color (h, w, 3) uint8   raw camera color (optional)
    observation.camera_depth        (h, w) float32    raw depth in metres, 0 = none (optional)
"""

from __future__ import annotations

import numpy as np
import torch

from lerobot_uncgrasp.constants import ACTION_NAMES, OBS_COLOR, OBS_HEIGHT, OBS_MASK, RAW_COLOR, RAW_DEPTH
from lerobot_uncgrasp.perception import TopDownMaps


def cell_observation_features(grid_shape: tuple[int, int], camera_shape: tuple[int, int] | None) -> dict:
    """Robot `observation_features`: key -> shape, as LeRobot robots describe them."""
    H, W = grid_shape
    features = {OBS_COLOR: (H, W, 3), OBS_HEIGHT: (1, H, W), OBS_MASK: (1, H, W)}
    if camera_shape is not None:
        h, w = camera_shape
        features[RAW_COLOR] = (h, w, 3)
        features[RAW_DEPTH] = (h, w)
    return features


def cell_action_features() -> dict:
    """Robot `action_features`: one float per grasp parameter (x, y, z [m], alpha, beta [rad])."""
    return dict.fromkeys(ACTION_NAMES, float)


def maps_to_observation(maps: TopDownMaps, raw_color: np.ndarray | None = None, raw_depth: np.ndarray | None = None) -> dict:
    obs = {
        OBS_COLOR: np.ascontiguousarray(maps.color, dtype=np.uint8),
        OBS_HEIGHT: np.asarray(maps.height, dtype=np.float32)[None],
        OBS_MASK: np.asarray(maps.mask, dtype=np.float32)[None],
    }
    if raw_color is not None:
        obs[RAW_COLOR] = np.ascontiguousarray(raw_color, dtype=np.uint8)
    if raw_depth is not None:
        obs[RAW_DEPTH] = np.asarray(raw_depth, dtype=np.float32)
    return obs


def observation_to_maps(obs: dict) -> TopDownMaps:
    """The TopDownMaps back from a cell observation (inverse of `maps_to_observation`)."""
    missing = [k for k in (OBS_COLOR, OBS_HEIGHT, OBS_MASK) if k not in obs]
    if missing:
        raise KeyError(f"Not a cell observation: missing {missing} (has {sorted(obs)})")
    return TopDownMaps(
        color=np.asarray(obs[OBS_COLOR], dtype=np.uint8),
        height=np.asarray(obs[OBS_HEIGHT], dtype=np.float32).reshape(np.shape(obs[OBS_COLOR])[:2]),
        mask=np.asarray(obs[OBS_MASK]).reshape(np.shape(obs[OBS_COLOR])[:2]) > 0.5,
    )


def observation_to_policy_batch(obs: dict, device: str | torch.device = "cpu") -> dict[str, torch.Tensor]:
    """A batch of one in the policy's layouts: color (1, 3, H, W) in [0, 1], height and mask (1, 1, H, W)."""
    return observation_to_maps(obs).to_policy_batch(device)
