"""Pre/post-processing pipelines of the `uncgrasp` policy.

Preprocessor: rename -> add batch dim -> device -> `uncgrasp_sanitize_maps` (shape checks, NaN-safe
height/mask) -> normalizer (identity by default: the network scales its inputs itself, and the
action is metric). Postprocessor: unnormalizer (identity) -> cpu. LeRobot's standard step names are
kept so that `lerobot-train --policy.path=...` can pass its usual overrides.

Normals are *not* computed here: the model computes them from the height map in its forward
path, after augmentation, so a rotated height map always comes with consistently rotated normals.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    EnvTransition,
    ObservationProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    TransitionKey,
)
from lerobot.processor.converters import (
    batch_to_transition,
    policy_action_to_transition,
    transition_to_batch,
    transition_to_policy_action,
)
from lerobot.processor.factory import make_default_policy_processor_steps
from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME

from lerobot_uncgrasp.constants import (
    GRASP_PIXEL,
    GRASP_Q,
    GRASP_UNCERTAINTY,
    OBS_COLOR,
    OBS_HEIGHT,
    OBS_MASK,
    TARGET_ACTION,
    TARGET_Q,
)
from lerobot_uncgrasp.perception.topdown import color_to_unit
from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

BOOTSTRAP_WEIGHTS = "bootstrap.weights"  # optional (B, N) per-agent sample weights
# A valid height farther than this from the bin floor is a unit or calibration error, not a scene.
MAX_ABS_HEIGHT_M = 2.0
SUPERVISION_KEYS = (TARGET_Q, TARGET_ACTION, GRASP_PIXEL, GRASP_Q, GRASP_UNCERTAINTY, BOOTSTRAP_WEIGHTS)


def batch_to_uncgrasp_transition(batch: dict[str, Any]) -> EnvTransition:
    """LeRobot's `batch_to_transition`, carrying uncgrasp's supervision keys as complementary data.

    LeRobot's converter keeps only `observation.*`, action, reward, done and a fixed set of
    complementary keys, so "target.q", "grasp.pixel", ... would not reach `forward`. Its inverse,
    `transition_to_batch`, already puts all complementary data back into the batch."""
    transition = batch_to_transition(batch)
    supervision = {k: batch[k] for k in SUPERVISION_KEYS if k in batch}
    if supervision:
        transition[TransitionKey.COMPLEMENTARY_DATA] = {**(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}), **supervision}
    return transition


def sanitize_maps(observation: dict[str, Any], height: int, width: int) -> dict[str, Any]:
    """Check and clean the three map inputs in place of a new dict.

    Accepts color (B, 3, H, W) / (3, H, W) float in [0, 1] or uint8, height and mask (B, 1, H, W),
    (B, H, W), (1, H, W) or (H, W). Returns color (B, 3, H, W) float, height and mask (B, 1, H, W)
    float with NaN/inf heights marked invalid (mask 0, height 0) and the mask binarised. Wrong
    shapes raise a ValueError naming the key."""
    for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK):
        if key not in observation:
            raise ValueError(f"uncgrasp needs {key!r} in the observation; got keys {sorted(observation)}")
        if not isinstance(observation[key], torch.Tensor):
            raise ValueError(f"{key} must be a torch.Tensor, got {type(observation[key]).__name__}")
    out = dict(observation)
    color = observation[OBS_COLOR]
    if color.ndim == 3:
        color = color.unsqueeze(0)
    if color.ndim != 4 or tuple(color.shape[1:]) != (3, height, width):
        raise ValueError(f"{OBS_COLOR} must be (B, 3, {height}, {width}), got {tuple(observation[OBS_COLOR].shape)}")
    color = color_to_unit(color)
    out[OBS_COLOR] = torch.nan_to_num(color, nan=0.0, posinf=1.0, neginf=0.0)

    maps = {}
    for key in (OBS_HEIGHT, OBS_MASK):
        value = observation[key]
        if value.ndim == 2:
            value = value[None, None]
        elif value.ndim == 3:
            value = value.unsqueeze(1)  # (B, H, W) or an unbatched (1, H, W): both give (B, 1, H, W)
        if value.ndim != 4 or tuple(value.shape[1:]) != (1, height, width):
            raise ValueError(f"{key} must be (B, 1, {height}, {width}), got {tuple(observation[key].shape)}")
        maps[key] = value.float()
    h, m = maps[OBS_HEIGHT], maps[OBS_MASK]
    if h.shape[0] != m.shape[0] or h.shape[0] != color.shape[0]:
        raise ValueError(
            f"batch sizes differ: {OBS_COLOR} {tuple(color.shape)}, {OBS_HEIGHT} {tuple(h.shape)}, {OBS_MASK} {tuple(m.shape)}"
        )
    if h.shape[0] == 0:
        raise ValueError(f"uncgrasp got an empty batch (0 samples in {OBS_HEIGHT} {tuple(h.shape)}): give at least one observation")
    valid = torch.isfinite(h) & (torch.nan_to_num(m, nan=0.0) > 0.5)
    implausible = valid & (h.abs() > MAX_ABS_HEIGHT_M)
    if implausible.any():
        worst = float(h[implausible].abs().max())
        raise ValueError(
            f"{OBS_HEIGHT} holds {int(implausible.sum())} valid heights beyond +-{MAX_ABS_HEIGHT_M} m (largest {worst:.4g}): "
            f"heights are metres above the bin floor (millimetres? a wrong floor?); mark unknown pixels invalid in {OBS_MASK}"
        )
    out[OBS_HEIGHT] = torch.where(valid, h, torch.zeros_like(h))
    out[OBS_MASK] = valid.float()
    return out


def check_policy_maps(observation: dict[str, Any], height: int, width: int) -> None:
    """The policy's input contract, as `sanitize_maps` (the preprocessor) leaves it: color
    (B, 3, H, W) float, height and mask (B, 1, H, W) float. Checks the keys, types and shapes only,
    so the maps are cleaned once, by the preprocessor; a wrong input raises a ValueError naming the key."""
    for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK):
        if key not in observation:
            raise ValueError(f"uncgrasp needs {key!r} in the observation; got keys {sorted(observation)}")
        value = observation[key]
        if not isinstance(value, torch.Tensor):
            raise ValueError(f"{key} must be a torch.Tensor, got {type(value).__name__}")
        channels = 3 if key == OBS_COLOR else 1
        if value.ndim != 4 or tuple(value.shape[1:]) != (channels, height, width):
            raise ValueError(
                f"{key} must be (B, {channels}, {height}, {width}), got {tuple(value.shape)}: "
                f"run the observation through the policy's preprocessor (make_uncgrasp_pre_post_processors)"
            )
        if not value.is_floating_point():
            raise ValueError(
                f"{key} must be float, got {value.dtype}: run the observation through the policy's preprocessor "
                f"(make_uncgrasp_pre_post_processors), which scales uint8 color to [0, 1]"
            )
    sizes = {key: observation[key].shape[0] for key in (OBS_COLOR, OBS_HEIGHT, OBS_MASK)}
    if len(set(sizes.values())) != 1:
        raise ValueError(f"batch sizes differ: {sizes}")
    if 0 in sizes.values():
        raise ValueError(f"uncgrasp got an empty batch ({sizes}): give at least one observation")


@ProcessorStepRegistry.register(name="uncgrasp_sanitize_maps")
@dataclass
class UncGraspSanitizeMapsStep(ObservationProcessorStep):
    """Shape-checks the top-down maps, adds the batch/channel axes height and mask lack, and marks
    NaN/inf heights invalid (see `sanitize_maps`)."""

    map_height: int = 96
    map_width: int = 128

    def observation(self, observation):
        return sanitize_maps(observation, self.map_height, self.map_width)

    def get_config(self) -> dict[str, Any]:
        return {"map_height": self.map_height, "map_width": self.map_width}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def make_uncgrasp_pre_post_processors(
    config: UncGraspConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The uncgrasp pre- and post-processor pipelines (see the module docstring)."""
    s = make_default_policy_processor_steps(config, dataset_stats)
    sanitize = UncGraspSanitizeMapsStep(map_height=config.map_height, map_width=config.map_width)
    return (
        PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](
            steps=[s.rename_observations, s.add_batch_dim, s.to_device, sanitize, s.normalize],
            name=POLICY_PREPROCESSOR_DEFAULT_NAME,
            to_transition=batch_to_uncgrasp_transition,
            to_output=transition_to_batch,
        ),
        PolicyProcessorPipeline[PolicyAction, PolicyAction](
            steps=[s.unnormalize, s.to_cpu],
            name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
            to_transition=policy_action_to_transition,
            to_output=transition_to_policy_action,
        ),
    )


def make_uncgrasp_pre_post_processors_from_pretrained(
    config: UncGraspConfig,
    pretrained_path: str | Path,
    revision: str | None = None,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    dataset_meta: Any | None = None,
    preprocessor_overrides: dict[str, Any] | None = None,
    postprocessor_overrides: dict[str, Any] | None = None,
    preprocessor_config_filename: str = f"{POLICY_PREPROCESSOR_DEFAULT_NAME}.json",
    postprocessor_config_filename: str = f"{POLICY_POSTPROCESSOR_DEFAULT_NAME}.json",
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The pipelines saved with a checkpoint, with uncgrasp's batch converter (converters are not
    serialised). LeRobot's `make_pre_post_processors(config, pretrained_path=...)` calls this. A Hub
    repo id resolves as the policy's does (a shipped one falls back to its shipped copy offline)."""
    from lerobot_uncgrasp.hub.transfer import resolve_pretrained

    pretrained_path = resolve_pretrained(pretrained_path, revision=revision)
    preprocessor = PolicyProcessorPipeline.from_pretrained(
        pretrained_model_name_or_path=pretrained_path,
        config_filename=preprocessor_config_filename,
        overrides=preprocessor_overrides,
        to_transition=batch_to_uncgrasp_transition,
        to_output=transition_to_batch,
        revision=revision,
    )
    postprocessor = PolicyProcessorPipeline.from_pretrained(
        pretrained_model_name_or_path=pretrained_path,
        config_filename=postprocessor_config_filename,
        overrides=postprocessor_overrides,
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
        revision=revision,
    )
    return preprocessor, postprocessor
