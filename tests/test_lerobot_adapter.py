"""Pins the LeRobot behaviour that `lerobot_uncgrasp.datasets.lerobot_adapter` works around, and
checks that the adapter gives every dataset the same per-channel map statistics."""

import numpy as np
import pytest

from lerobot_uncgrasp.datasets.lerobot_adapter import dense_map_keys, per_channel_map_stats, per_channel_stats


def test_lerobot_still_gives_nd_float_features_length_dependent_stats():
    """If this fails, LeRobot's stats of N-d float features no longer depend on the episode length:
    delete lerobot_adapter.per_channel_map_stats and use LeRobot's stats."""
    from lerobot.datasets.compute_stats import compute_episode_stats

    features = {"m": {"dtype": "float32", "shape": (1, 4, 5)}}
    one = compute_episode_stats({"m": np.random.rand(1, 1, 4, 5).astype(np.float32)}, features)
    many = compute_episode_stats({"m": np.random.rand(3, 1, 4, 5).astype(np.float32)}, features)
    assert one["m"]["mean"].shape != many["m"]["mean"].shape


def test_per_channel_stats_reduce_all_but_the_channel_axis():
    values = np.stack([np.full((2, 3, 4), i, dtype=np.float32) for i in range(4)])
    values[:, 1] += 10
    stats = per_channel_stats(values, (2, 3, 4))
    assert stats["mean"].shape == (2, 1, 1)
    np.testing.assert_allclose(stats["mean"].ravel(), [1.5, 11.5])
    assert int(stats["count"][0]) == 4
    with pytest.raises(ValueError, match="per-channel"):
        per_channel_stats(values.reshape(4, -1), (24,))


def test_one_frame_and_many_frame_episodes_store_the_same_stats_layout(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.height": {"dtype": "float32", "shape": (1, 4, 5), "names": None},
        "observation.state": {"dtype": "float32", "shape": (2,), "names": None},
    }
    assert dense_map_keys(features) == ["observation.height"]
    ds = LeRobotDataset.create("local/adapter", fps=1, features=features, root=tmp_path / "ds", use_videos=False)
    for length in (1, 3):
        frames = [
            {"observation.height": np.random.rand(1, 4, 5).astype(np.float32),
             "observation.state": np.zeros(2, np.float32), "task": "t"}
            for _ in range(length)
        ]
        for f in frames:
            ds.add_frame(f)
        with per_channel_map_stats(ds, lambda frames=frames: frames):
            ds.save_episode()
    ds.finalize()
    assert "save_episode" not in vars(ds.meta)  # the wrapper is gone after the block
    assert ds.meta.stats["observation.height"]["mean"].shape == (1, 1, 1)
    assert int(ds.meta.stats["observation.height"]["count"][0]) == 4
    assert ds.meta.stats["observation.state"]["mean"].shape == (2,)


def test_lerobot_parser_still_keeps_config_file_paths_in_module_state():
    """If this fails, LeRobot's parser state moved: update or drop reset_lerobot_parser_state."""
    from lerobot.configs import parser

    from lerobot_uncgrasp.datasets.lerobot_adapter import reset_lerobot_parser_state

    parser._config_path_args["policy"] = "/somewhere"
    assert parser.get_path_arg("policy", args=[]) == "/somewhere"  # a stale path leaks into the next parse
    reset_lerobot_parser_state()
    assert parser.get_path_arg("policy", args=[]) is None
