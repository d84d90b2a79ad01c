"""The one place where uncgrasp works around LeRobot because it has no public way (lerobot 0.7.1):
the statistics of N-d map features (below), and `reset_lerobot_parser_state` (its docstring).

LeRobot's `compute_episode_stats` gives an N-d float feature, such as our (C, H, W) maps,
per-element statistics whose layout depends on the episode's length: (C, H, W) for a one-frame
episode, (W,) for a longer one (the multi-frame path flattens all but the last axis). Aggregating
the two fails, and a pretraining scene (one frame) and a grasp bin (several attempts) would store
`observation.height` stats of different shapes. `LeRobotDataset.save_episode` takes no statistics,
so `per_channel_map_stats` wraps the dataset's own `meta.save_episode` for the length of one
`save_episode` call and puts per-channel statistics (C, 1, 1), LeRobot's image layout, in their
place. `tests/test_lerobot_adapter.py` pins LeRobot's behaviour: when it fails, LeRobot has fixed
the layout and this module can go.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import numpy as np


def dense_map_keys(features: dict) -> list[str]:
    """The float features with two or more axes: the top-down maps and their targets."""
    return [k for k, ft in features.items() if ft["dtype"] == "float32" and len(ft["shape"]) >= 2]


def per_channel_stats(values: np.ndarray, feature_shape: tuple[int, ...]) -> dict[str, np.ndarray]:
    """LeRobot-style stats of a stack of maps (N, *feature_shape), reduced over all but the channel
    axis: (C, 1, 1) for (C, H, W) features, (1, 1) for (H, W) ones (both broadcast onto the map)."""
    from lerobot.datasets.compute_stats import get_feature_stats

    if len(feature_shape) not in (2, 3):
        raise ValueError(f"per-channel stats need (C, H, W) or (H, W) maps, got {feature_shape}")
    channels = feature_shape[0] if len(feature_shape) == 3 else 1
    values = np.asarray(values, dtype=np.float64).reshape(-1, channels, *feature_shape[-2:])
    stats = get_feature_stats(values, axis=(0, 2, 3), keepdims=True)
    out_shape = (channels, 1, 1) if len(feature_shape) == 3 else (1, 1)
    return {k: v if k == "count" else v.reshape(out_shape) for k, v in stats.items()}


@contextlib.contextmanager
def per_channel_map_stats(dataset, episode_frames: Callable[[], list[dict]]) -> Iterator[None]:
    """Within the block, `dataset.save_episode()` stores per-channel stats for the dense maps of
    `episode_frames()` (the frames of the episode being saved) instead of LeRobot's per-element ones."""
    meta = dataset.meta
    features = meta.features
    keys = dense_map_keys(features)
    save = meta.save_episode

    def save_episode(episode_index, episode_length, episode_tasks, episode_stats, episode_metadata):
        stats = dict(episode_stats)
        frames = episode_frames()
        for key in keys:
            values = np.stack([np.asarray(f[key], dtype=np.float32) for f in frames])
            stats[key] = per_channel_stats(values, tuple(features[key]["shape"]))
        return save(episode_index, episode_length, episode_tasks, stats, episode_metadata)

    meta.save_episode = save_episode
    try:
        yield
    finally:
        del meta.save_episode  # back to the class's method


def reset_lerobot_parser_state() -> None:
    """Forget the config-file state LeRobot's `parser.wrap` keeps in module globals.

    LeRobot (0.7.1) stores a `--config_path` file's `<field>.path` and its other values in module-level
    dicts that `get_path_arg` / `get_yaml_overrides` read, and clears them only when a new config file
    is parsed, so a second command parsed in the same process can see the first one's `policy.path`.
    A command line parses once per process; a process that parses several (the CLI tests) calls this
    before each parse. There is no public reset."""
    from lerobot.configs import parser

    parser._config_path_args.clear()
    parser._config_yaml_overrides.clear()
