"""The grasp-episode dataset: schema, round trip, and crash safety under a real SIGKILL."""

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from lerobot_uncgrasp.constants import ACTION, GRASP_PIXEL, OBS_COLOR, OBS_HEIGHT, OBS_MASK, REWARD
from lerobot_uncgrasp.datasets.episodes import (
    GraspAttempt,
    GraspEpisodeWriter,
    grasp_episode_features,
    load_grasp_attempts,
)
from lerobot_uncgrasp.perception import TopDownMaps

H, W = 8, 12


def make_attempt(i: int, rng=None) -> GraspAttempt:
    rng = rng or np.random.default_rng(i)
    maps = TopDownMaps(
        color=rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
        height=(rng.random((H, W)) * 0.12).astype(np.float32),
        mask=rng.random((H, W)) > 0.3,
    )
    return GraspAttempt(
        maps=maps,
        action=np.array([0.4 + i * 1e-3, 0.01, 0.05, 0.1, -0.2], dtype=np.float32),
        success=i % 3 == 0,
        pixel=(i % H, (2 * i) % W),
        q=0.25,
        uncertainty=0.125,
        ucb_ratio=1.0,
        explore=True,
        policy_step=10 * i,
        objects_remaining=17 - i,
        scene_seed=42,
    )


def test_features_name_every_transition_key():
    f = grasp_episode_features((H, W), camera_shape=(6, 8))
    assert f[OBS_HEIGHT]["shape"] == (1, H, W) and f[OBS_HEIGHT]["dtype"] == "float32"
    assert f[OBS_COLOR]["dtype"] == "image" and f[ACTION]["shape"] == (5,)
    assert f[GRASP_PIXEL]["dtype"] == "int64"
    assert "observation.camera_depth" in f
    with pytest.raises(ValueError, match="positive"):
        grasp_episode_features((0, W))


def test_round_trip_keeps_maps_exact_in_metres(tmp_path):
    root = tmp_path / "replay"
    w = GraspEpisodeWriter(root, grid_shape=(H, W))
    written = [make_attempt(i) for i in range(5)]
    for a in written[:3]:
        w.add_attempt(a)
    assert w.end_episode() == 0
    for a in written[3:]:
        w.add_attempt(a)
    assert w.num_episodes == 1 and w.num_frames == 3 and len(w.pending_attempts) == 2

    back = load_grasp_attempts(root)
    assert len(back) == 5
    first_bin_only = tmp_path / "fresh"
    GraspEpisodeWriter(first_bin_only, grid_shape=(H, W)).add_attempt(written[0])
    assert len(load_grasp_attempts(first_bin_only)) == 1  # nothing committed yet: read from the journal
    for a, b in zip(written, back, strict=True):
        np.testing.assert_array_equal(a.maps.color, b.maps.color)
        np.testing.assert_allclose(a.maps.height, b.maps.height, rtol=0, atol=1e-7)  # metres, not mm
        np.testing.assert_array_equal(a.maps.mask, b.maps.mask)
        np.testing.assert_allclose(a.action, b.action)
        assert a.success == b.success and tuple(a.pixel) == tuple(b.pixel) and b.scene_seed == 42
    assert back[2].done and not back[0].done  # the end of a bin is marked

    ds = w.open_dataset()  # a normal LeRobotDataset: what lerobot-train reads
    assert len(ds) == 3 and ds.meta.total_episodes == 1
    item = ds[0]
    assert item[OBS_COLOR].shape == (3, H, W) and item[OBS_MASK].shape == (1, H, W)
    assert float(item[REWARD]) == 1.0


def test_bad_attempts_are_refused_before_touching_disk(tmp_path):
    w = GraspEpisodeWriter(tmp_path / "r", grid_shape=(H, W))
    bad = make_attempt(0)
    bad.action = np.zeros(3, dtype=np.float32)
    with pytest.raises(ValueError, match="5 values"):
        w.add_attempt(bad)
    other = make_attempt(1)
    other.maps = TopDownMaps(np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.float32), np.ones((4, 4), bool))
    with pytest.raises(ValueError, match="stores"):
        w.add_attempt(other)
    assert w.pending_attempts == []
    with pytest.raises(ValueError, match="grid_shape"):
        GraspEpisodeWriter(tmp_path / "none")


CHILD = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from test_episodes import make_attempt, H, W
    from lerobot_uncgrasp.datasets.episodes import GraspEpisodeWriter
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, total, per_bin, die_in_fold = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    if die_in_fold >= 0:  # SIGKILL ourselves inside the fold: after the data is saved, before finalize
        real = LeRobotDataset.save_episode
        def save_then_die(self, *a, **k):
            real(self, *a, **k)
            if self.meta.total_episodes - 1 == die_in_fold:
                os.kill(os.getpid(), signal.SIGKILL)
        LeRobotDataset.save_episode = save_then_die
    w = GraspEpisodeWriter(root, grid_shape=(H, W))
    i = w.num_attempts
    while i < total:
        w.add_attempt(make_attempt(i))
        print("acked", i, flush=True)
        i += 1
        if len(w.pending_attempts) >= per_bin:
            w.end_episode()
    w.end_episode()
    print("finished", flush=True)
    """
)


def _child(tmp_path, root, total, per_bin, die_in_fold=-1):
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(tests=os.path.dirname(__file__)))
    env = dict(os.environ, HF_HUB_OFFLINE="1")
    return subprocess.Popen(
        [sys.executable, str(script), str(root), str(total), str(per_bin), str(die_in_fold)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def test_sigkill_loses_nothing_acknowledged_and_duplicates_nothing(tmp_path):
    root = tmp_path / "replay"
    total, per_bin = 11, 3
    acked = set()

    # 1. killed from outside between attempts, in the middle of the second bin
    p = _child(tmp_path, root, total, per_bin)
    for line in p.stdout:
        acked.add(int(line.split()[1]))
        if len(acked) == 5:
            p.send_signal(signal.SIGKILL)
            break
    p.wait()
    assert p.returncode == -signal.SIGKILL

    # 2. rerun, and it kills itself inside the fold of the third bin (data written, metadata not final)
    p = _child(tmp_path, root, total, per_bin, die_in_fold=2)
    acked |= {int(line.split()[1]) for line in p.stdout if line.startswith("acked")}
    p.wait()
    assert p.returncode == -signal.SIGKILL

    # 3. rerun to the end
    p = _child(tmp_path, root, total, per_bin)
    out, err = p.communicate()
    assert p.returncode == 0 and "finished" in out, err[-3000:]
    acked |= {int(line.split()[1]) for line in out.splitlines() if line.startswith("acked")}

    back = load_grasp_attempts(root)
    seen = [round((a.action[0] - 0.4) * 1e3) for a in back]
    assert seen == list(range(total))  # every attempt once, in order
    assert acked == set(range(total))
    ds = GraspEpisodeWriter(root).open_dataset()
    # bins [0-2] [3-5] [6-9] (the rolled-back bin resumed with one more attempt) [10]
    assert ds.meta.total_episodes == len(ds.meta.episodes) == 4 and len(ds) == total


def test_episodes_recorded_under_the_old_scene_seed_name_are_read_and_resumed(tmp_path, monkeypatch):
    """Grasp episodes once stored the seed as `episode.scene_seed`; it is `scene.seed` now (as in the
    pretraining datasets). An old dataset still reads back, and resuming it keeps its column."""
    import lerobot_uncgrasp.datasets.episodes as episodes
    from lerobot_uncgrasp.constants import SCENE_SEED

    current = episodes.grasp_episode_features

    def old_features(*args, **kwargs):
        features = current(*args, **kwargs)
        features[episodes.LEGACY_SCENE_SEED] = features.pop(SCENE_SEED)
        return features

    monkeypatch.setattr(episodes, "grasp_episode_features", old_features)
    root = tmp_path / "old"
    first = make_attempt(0)
    first.scene_seed = 7
    writer = GraspEpisodeWriter(root, grid_shape=(H, W))
    writer.add_attempt(first)
    writer.end_episode()
    monkeypatch.undo()
    resumed = GraspEpisodeWriter(root)
    assert episodes.LEGACY_SCENE_SEED in resumed.features and SCENE_SEED not in resumed.features
    second = make_attempt(1)
    second.scene_seed = 8
    resumed.add_attempt(second)
    resumed.end_episode()
    assert [a.scene_seed for a in load_grasp_attempts(root)] == [7, 8]
    assert SCENE_SEED in grasp_episode_features((H, W))
