"""The live view (`lerobot_uncgrasp.viz.live_view`): `uncgrasp-record --display_data=true` on the twin saves
a Rerun recording that Rerun's own reader opens, holding the maps, the reward and uncertainty maps, the
chosen grasp and the success rate; with the display off nothing imports Rerun and the decisions are the
same; an online actor logs its grasps; where no viewer can be shown the recording is saved, and said."""

from __future__ import annotations

import logging
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from small_nets import TWO_LEVEL_NET

from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.robot.config import FrankaSuctionCellSimConfig
from lerobot_uncgrasp.robot.record import RecordGraspsConfig, record_grasps
from lerobot_uncgrasp.viz.live_view import LiveViewTarget, check_display_args, live_view_target, unused_path

H, W = 24, 32
SMALL = dict(map_height=H, map_width=W, device="cpu", **TWO_LEVEL_NET)
MAPS = ["color", "height", "reward", "ucb", "uncertainty/epistemic", "uncertainty/aleatoric", "uncertainty/total"]


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    from checkpoints import save_untrained_checkpoint

    from lerobot_uncgrasp.policy import UncGraspConfig

    return save_untrained_checkpoint(UncGraspConfig(**SMALL), tmp_path_factory.mktemp("ckpt") / "pretrained_model")


def record(policy_dir, tmp_path: Path, name: str, **display) -> dict:
    cell = tmp_path / "cell"
    if not cell.exists():
        shutil.copytree(load_cell().directory, cell)
    robot = FrankaSuctionCellSimConfig(cell=str(cell), map_height=H, map_width=W, num_objects=3, seed=5, camera_width=160,
                                       camera_height=120, calibration_dir=tmp_path / "calib", include_camera_frames=False)
    cfg = RecordGraspsConfig(robot=robot, policy_path=str(policy_dir), repo_id="local/test", root=str(tmp_path / name),
                             num_bins=1, attempts_per_bin=2, **display)
    return record_grasps(cfg)


def read_recording(path: Path) -> dict[str, list]:
    """Entity path -> its chunks, as Rerun's own reader gives them."""
    from rerun.chunk import RrdReader

    chunks: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    return chunks


def by_grasp(chunks, component: str) -> dict[int, object]:
    """`component` (e.g. "Scalars:scalars") of an entity per `grasp` index (the last row logged at each)."""
    rows = []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        col = next(n for n in batch.schema.names if n.endswith(component))
        rows += zip(batch.column("grasp").to_pylist(), batch.column("log_time").to_pylist(), batch.column(col).to_pylist(),
                    strict=True)
    return {grasp: value for grasp, _, value in sorted(rows, key=lambda r: (r[0], r[1]))}


def test_record_with_display_saves_a_recording_rerun_opens(policy_dir, tmp_path, monkeypatch):
    from lerobot.datasets import LeRobotDataset

    # Display off first, with Rerun made unimportable: a run without the view must never touch it.
    with monkeypatch.context() as m:
        m.setitem(sys.modules, "rerun", None)
        plain = record(policy_dir, tmp_path, "plain")
    assert "live_view" not in plain and not list(tmp_path.glob("*.rrd"))

    path = tmp_path / "views" / "live.rrd"
    stats = record(policy_dir, tmp_path, "shown", display_data=True, display_path=str(path))
    assert stats["live_view"] == str(path) and stats["attempts"] == plain["attempts"] >= 2
    chunks = read_recording(path)
    expected = [f"/maps/{m}" for m in MAPS] + [f"/maps/{m}/grasp" for m in MAPS] + [
        "/grasp/q", "/grasp/uncertainty", "/grasp/tilt_deg", "/grasp/success", "/success_rate/running",
        "/success_rate/recent", "/events"]
    assert set(expected) <= set(chunks), sorted(set(expected) - set(chunks))
    n = stats["attempts"]
    for entity in (f"/maps/{m}" for m in MAPS):
        assert sum(c.num_rows for c in chunks[entity]) == n, entity  # one image per attempt, on the grasp timeline
        assert all("grasp" in c.timeline_names and not c.is_static for c in chunks[entity])
    running = by_grasp(chunks["/success_rate/running"], "Scalars:scalars")
    assert sorted(running) == list(range(n)) and np.isclose(running[n - 1][0], stats["successes"] / n)

    # The marker sits on the pixel that was grasped, and the view changes nothing the policy decides.
    frames = [LeRobotDataset("local/test", root=tmp_path / name) for name in ("plain", "shown")]
    pixels = [[tuple(int(v) for v in ds[i]["grasp.pixel"]) for i in range(len(ds))] for ds in frames]
    assert pixels[0] == pixels[1]
    markers = by_grasp(chunks["/maps/reward/grasp"], "Points2D:positions")
    assert [tuple(markers[i][0]) for i in range(n)] == [(c + 0.5, r + 0.5) for r, c in pixels[1]]
    from rerun.chunk import RrdReader

    assert RrdReader(path).blueprints(), "the layout (one view per map, the rates, the events) travels with the file"


def test_an_online_actor_logs_its_grasps_to_its_own_file(tmp_path):
    """The actor of `uncgrasp-online` (here without Ray: its decision and the grasp, as `run` does them)."""
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online.actor import GraspActor, attempt_grasp
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

    target = LiveViewTarget("11111111-2222-4333-8444-555555555555", path=tmp_path / "live.rrd").for_actor(1, num_actors=2)
    env = UncGraspBinEnvConfig(task="hard", num_objects=3, camera_width=160, camera_height=120, map_height=H, map_width=W)
    actor = GraspActor(actor_id=1, policy_cfg=UncGraspConfig(**SMALL), init_path=None, env_cfg=env, replay=None,
                       params=None, policy_step=7, live_view=target)
    actor.env.reset(seed=3)
    maps = actor.env.unwrapped.last_maps
    action, _ = actor._decide(maps, seq=4)
    batch = actor.preprocessor(maps.to_policy_batch())
    expected_q = actor.policy.predict_maps(batch)["q"][0].numpy()
    success, *_ = attempt_grasp(actor.env, action)
    actor.live_view.log_outcome(success)
    assert actor.live_view.close() == tmp_path / "live.actor1.rrd"
    chunks = read_recording(tmp_path / "live.actor1.rrd")
    assert {"/actor1/maps/reward", "/actor1/maps/uncertainty/epistemic", "/actor1/success_rate/running"} <= set(chunks)
    reward = chunks["/actor1/maps/reward"][0].to_record_batch()
    assert reward.column("grasp").to_pylist() == [4] and reward.column("policy_step").to_pylist() == [7]
    buffer = reward.column("DepthImage:buffer").to_pylist()[0]  # the row's one image, as bytes
    shown = np.asarray(buffer, dtype=np.uint8).reshape(-1).view(np.float16).reshape(H, W).astype(np.float32)
    valid = batch["observation.valid_mask"][0, 0].numpy() > 0.5
    assert valid.any() and not shown[~valid].any()  # no depth: no data
    np.testing.assert_allclose(shown[valid], expected_q[valid], rtol=1e-3, atol=1e-4)  # the Q map it chose on (float16)


def test_without_a_screen_the_view_is_saved_where_the_log_says(tmp_path, monkeypatch, caplog):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    default = tmp_path / "run" / "live.rrd"
    with caplog.at_level(logging.WARNING):
        target = live_view_target(None, None, None, default_path=default)
    assert target.path == default and target.url is None
    assert str(default) in caplog.text and "no screen" in caplog.text
    assert live_view_target(None, "10.0.0.5", 9877, default).url == "rerun+http://10.0.0.5:9877/proxy"
    assert live_view_target(str(tmp_path / "x.rrd"), None, None, default).path == tmp_path / "x.rrd"


@pytest.mark.parametrize("args, message", [
    (("x.rrd", None, 9876), "go together"),
    (("x.rrd", "10.0.0.5", 9876), "not both"),
    ((None, "10.0.0.5", 0), "port number"),
    (("outputs/live.mp4", None, None), "end in .rrd"),
])
def test_display_flags_that_make_no_target_are_refused(args, message):
    with pytest.raises(ValueError, match=message):
        check_display_args(*args)


def test_an_existing_recording_is_never_overwritten(tmp_path):
    path = tmp_path / "live.rrd"
    assert unused_path(path) == path
    path.write_bytes(b"earlier run")
    (tmp_path / "live-1.rrd").write_bytes(b"earlier still")
    assert unused_path(path) == tmp_path / "live-2.rrd"
