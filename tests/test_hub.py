"""Hub push/pull: the round trip through local folders in the exact Hub layout, and the push path
against a STAND-IN of the Hub HTTP API (`hub_standin.StandInHub`, a small HTTP server on 127.0.0.1 that
`HfApi(endpoint=...)` talks to), including an upload cut off mid-way and its retry. Nothing here reaches
the real Hub. Downloads from the stand-in (policy, lerobot-eval, LeRobotDataset): test_hub_roundtrip.py."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pytest
import torch
from hub_standin import SilentServer, StandInHub
from safetensors.torch import save_file

from lerobot_uncgrasp.hub import (
    HubLayoutError,
    HubSync,
    SyncJob,
    find_pretrained_model,
    pull_checkpoint,
    pull_dataset,
    push_checkpoint,
    push_dataset,
    stage_checkpoint,
    stage_dataset,
)
from lerobot_uncgrasp.hub.cards import CELL_METADATA
from lerobot_uncgrasp.hub.limits import HubLimits, HubUnavailable, set_hub_limits
from lerobot_uncgrasp.hub.sync import folder_fingerprint


# ----------------------------------------------------------------------------- stand-in Hub
@pytest.fixture
def hub(monkeypatch):
    import huggingface_hub.constants as hf_constants

    # The test session runs with HF_HUB_OFFLINE=1; this stand-in lives on 127.0.0.1, so lift it here only.
    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)
    server = StandInHub().start()
    yield server
    server.stop()


@pytest.fixture(autouse=True)
def no_backoff_sleep(monkeypatch):
    """HfApi retries a failed request up to 5 times itself, sleeping 1, 2, 4, 8, 8 s; the retries
    still happen here, only their sleeps are skipped (they would add 23 s per failed push)."""
    import time as real_time
    import types

    import huggingface_hub.utils._http as hf_http

    fake_time = types.SimpleNamespace(**{k: getattr(real_time, k) for k in dir(real_time) if not k.startswith("_")})
    fake_time.sleep = lambda s: None
    monkeypatch.setattr(hf_http, "time", fake_time)


@pytest.fixture(autouse=True)
def one_try_per_push():
    """The sync tests count HfApi's own retries and the sync's; our bounded call's retries are tested
    on their own below, so here each push is one try (with a deadline)."""
    previous = set_hub_limits(HubLimits(connect_s=5, read_s=10, deadline_s=60, retries=0, backoff_s=0))
    yield
    set_hub_limits(previous)


@pytest.fixture
def api(hub):
    from huggingface_hub import HfApi

    return HfApi(endpoint=hub.endpoint, token="hf_standin_token")


# ----------------------------------------------------------------------------- local data
@pytest.fixture
def checkpoint(tmp_path) -> Path:
    """A LeRobot training output: run/checkpoints/000500/pretrained_model, `last` pointing at it."""
    ckpt = tmp_path / "run" / "checkpoints" / "000500" / "pretrained_model"
    ckpt.mkdir(parents=True)
    (ckpt.parent / "training_state").mkdir()
    (ckpt.parent / "training_state" / "training_step.json").write_text(json.dumps({"step": 500}))
    (ckpt.parent / "training_state" / "online_state.json").write_text(json.dumps({"step": 500, "grasps": 812, "replay": [1, 2]}))
    policy_cfg = {"type": "uncgrasp", "num_agents": 3, "critic": "mv", "uncertainty": "epistemic", "delta_schedule": "cosine"}
    (ckpt / "config.json").write_text(json.dumps(policy_cfg))
    train_cfg = {"steps": 500, "batch_size": 12, "output_dir": str(tmp_path / "run"),
                 "dataset": {"repo_id": "user/grasps", "root": str(tmp_path / "datasets" / "grasps")}}
    (ckpt / "train_config.json").write_text(json.dumps(train_cfg))
    (ckpt / "policy_preprocessor.json").write_text(json.dumps({"name": "policy_preprocessor", "steps": []}))
    save_file({"actor.weight": torch.arange(12.0).reshape(3, 4)}, str(ckpt / "model.safetensors"))
    (tmp_path / "run" / "checkpoints" / "last").symlink_to("000500")
    return tmp_path / "run"


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory) -> Path:
    from lerobot.datasets import LeRobotDataset

    root = tmp_path_factory.mktemp("ds") / "grasps"
    feats = {
        "observation.height": {"dtype": "float32", "shape": (1, 4, 4), "names": None},
        "action": {"dtype": "float32", "shape": (5,), "names": ["x", "y", "z", "alpha", "beta"]},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
    }
    ds = LeRobotDataset.create("user/grasps", fps=1, root=root, features=feats, use_videos=False, robot_type="franka_suction_cell_sim")
    for _ in range(2):
        for i in range(3):
            frame = {"observation.height": np.zeros((1, 4, 4), np.float32), "action": np.zeros(5, np.float32)}
            ds.add_frame({**frame, "next.reward": np.array([i % 2], np.float32), "task": "ucb/epistemic/cosine"})
        ds.save_episode()
    ds.finalize()
    (root / CELL_METADATA).write_text(json.dumps({"name": "franka_suction_cell", "camera": {"fx": 615.0, "fy": 615.0, "cx": 320.0, "cy": 240.0}}))
    return root


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ----------------------------------------------------------------------------- tests
def test_checkpoint_round_trip_through_local_folders_in_hub_layout(checkpoint, tmp_path):
    staged = stage_checkpoint(checkpoint, tmp_path / "stage", "user/uncgrasp-policy", metrics={"grasp_success_rate": 0.79})
    files = tree(staged)
    assert set(files) == {"config.json", "train_config.json", "policy_preprocessor.json", "model.safetensors", "metrics.json", "README.md"}
    card = files["README.md"].decode()
    assert "library_name: lerobot" in card and "- user/grasps" in card
    assert "| num_agents | 3 |" in card and "| delta_schedule | `cosine` |" in card
    assert "| grasp_success_rate | 0.79 |" in card and '"steps": 500' in card
    assert "- Training steps: 500" in card and "| online_run.grasps | 812 |" in card
    pulled = pull_checkpoint(staged)
    src = find_pretrained_model(checkpoint)
    for name in ("config.json", "model.safetensors"):
        assert (pulled / name).read_bytes() == (src / name).read_bytes()
    # The publisher's local folders are not published; everything else of the training config is.
    published, local = json.loads((pulled / "train_config.json").read_text()), json.loads((src / "train_config.json").read_text())
    assert published["dataset"] == {"repo_id": "user/grasps", "root": None} and published["output_dir"] is None
    assert {k: v for k, v in published.items() if k not in ("dataset", "output_dir")} == {
        k: v for k, v in local.items() if k not in ("dataset", "output_dir")}


def test_dataset_round_trip_through_local_folders_in_hub_layout(dataset_root, tmp_path):
    staged = stage_dataset(dataset_root, tmp_path / "stage", "user/grasps")
    src, out = tree(dataset_root), tree(staged)
    assert set(out) == set(src) | {"README.md"} and all(out[k] == src[k] for k in src)
    card = out["README.md"].decode()
    assert "Episodes: 2" in card and "Frames: 6" in card and "successes: 2 (33.3 %)" in card
    assert "`ucb/epistemic/cosine`" in card and "fx=615.0" in card
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("user/grasps", root=pull_dataset(staged))
    assert ds.num_episodes == 2 and len(ds) == 6 and float(ds[1]["next.reward"]) == 1.0


def test_layout_errors_are_clear(tmp_path):
    with pytest.raises(HubLayoutError, match="config.json"):
        stage_checkpoint(tmp_path, tmp_path / "out", "user/x")
    with pytest.raises(HubLayoutError, match="meta/info.json"):
        stage_dataset(tmp_path, tmp_path / "out", "user/x")


def test_push_checkpoint_to_stand_in_hub_uploads_exactly_the_staged_layout(hub, api, checkpoint, tmp_path):
    url = push_checkpoint(checkpoint, "user/uncgrasp-policy", tmp_path / "stage", metrics={"clearing_rate": 0.9}, api=api)
    assert url.startswith(hub.endpoint)
    assert hub.repos[("model", "user/uncgrasp-policy")] == tree(tmp_path / "stage")
    # A folder holding what the Hub holds is a checkpoint the policy loader takes.
    mirror = tmp_path / "mirror"
    for rel, data in hub.repos[("model", "user/uncgrasp-policy")].items():
        (mirror / rel).parent.mkdir(parents=True, exist_ok=True)
        (mirror / rel).write_bytes(data)
    assert (pull_checkpoint(mirror) / "model.safetensors").read_bytes() == (find_pretrained_model(checkpoint) / "model.safetensors").read_bytes()


def test_push_dataset_to_stand_in_hub_tags_the_codebase_version(hub, api, dataset_root, tmp_path):
    push_dataset(dataset_root, "user/grasps", tmp_path / "stage", api=api)
    stored = hub.repos[("dataset", "user/grasps")]
    assert "meta/info.json" in stored and "README.md" in stored and any(k.startswith("data/") for k in stored)
    assert hub.tags[("dataset", "user/grasps")] == ["v3.0"]


def test_upload_cut_mid_way_is_retried_by_hfapi_without_a_half_commit(hub, api, checkpoint, tmp_path):
    hub.drop_commits = 1
    push_checkpoint(checkpoint, "user/policy", tmp_path / "stage", api=api)
    assert hub.requests.count("POST /api/models/user/policy/commit/main") == 2 and hub.commits == 1
    assert hub.repos[("model", "user/policy")] == tree(tmp_path / "stage")


def test_outage_longer_than_hfapi_retries_is_retried_by_the_sync_and_local_data_is_untouched(hub, api, dataset_root, tmp_path):
    before = folder_fingerprint(dataset_root)
    hub.drop_commits = 6  # more cut uploads than HfApi's own 5 retries
    job = SyncJob("dataset", dataset_root, "user/grasps")
    sync = HubSync([job], every_s=60, retry_base_s=0.01, api=api, staging_root=tmp_path / "staging")
    assert sync.push_job(job) is False  # never raises
    assert job.failures == 1 and job.last_error and ("dataset", "user/grasps") not in hub.tags
    assert hub.repos.get(("dataset", "user/grasps"), {}) == {}  # the cut commits left nothing half-written
    assert folder_fingerprint(dataset_root) == before
    assert sync.push_job(job) is True
    assert job.failures == 0 and job.pushes == 1 and "meta/info.json" in hub.repos[("dataset", "user/grasps")]
    commits = hub.commits
    assert sync.push_job(job) is True and hub.commits == commits  # nothing changed: nothing pushed
    assert sync.retry_delay(1) == 0.01 and sync.retry_delay(5) == 0.16 and sync.retry_delay(50) == 60


def test_background_sync_never_blocks_the_caller_and_retries_an_unreachable_hub(hub, api, checkpoint, dataset_root, tmp_path):
    hub.drop_commits = 8  # the first push of each job outlasts HfApi's retries: the sync's own retry is needed
    hub.hold_commits = threading.Event()
    jobs = [SyncJob("dataset", dataset_root, "user/grasps"), SyncJob("checkpoint", checkpoint, "user/policy")]
    sync = HubSync(jobs, every_s=0.05, retry_base_s=0.01, api=api, staging_root=tmp_path / "staging").start()
    assert hub.commit_started.wait(20)
    # The Hub is stuck mid-commit; the caller (the robot loop) carries on meanwhile.
    robot_steps = sum(1 for _ in range(1000))
    assert robot_steps == 1000 and sync._thread.is_alive() and all(j.pushes == 0 for j in jobs)
    hub.hold_commits.set()
    assert sync.stop(final_push=True, timeout_s=30)
    assert all(j.pushes >= 1 and j.failures == 0 for j in jobs)
    assert "model.safetensors" in hub.repos[("model", "user/policy")]
    assert "meta/info.json" in hub.repos[("dataset", "user/grasps")]


def test_unreachable_hub_is_reported_not_raised(tmp_path, checkpoint, monkeypatch):
    import huggingface_hub.constants as hf_constants
    from huggingface_hub import HfApi

    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)
    dead = HfApi(endpoint="http://127.0.0.1:9", token="hf_x")  # nothing listens on port 9 (discard)
    job = SyncJob("checkpoint", checkpoint, "user/policy")
    sync = HubSync([job], every_s=60, retry_base_s=0.01, api=dead, staging_root=tmp_path / "s")
    assert sync.sync_now() is False and job.failures == 1 and "Error" in job.last_error


def test_a_real_uncgrasp_checkpoint_round_trips_and_its_card_shows_the_uncertainty_settings(tmp_path):
    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    cfg = UncGraspConfig(map_height=24, map_width=32, device="cpu", trunk_channels=[8, 16], trunk_blocks=1, head_hidden=8,
                         critic="qr", num_quantiles=10, ucb_schedule="cosine")
    policy = UncGraspPolicy(cfg)
    src = tmp_path / "pretrained_model"
    pre, post = make_uncgrasp_pre_post_processors(cfg)
    policy.save_pretrained(src)
    pre.save_pretrained(src)
    staged = stage_checkpoint(src, tmp_path / "stage", "user/qr10")
    card = (staged / "README.md").read_text()
    assert "| critic | `qr` |" in card and "| num_quantiles | 10 |" in card and "| ucb_schedule | `cosine` |" in card
    assert "| ensemble_size | 3 |" in card and "| uncertainty | `epistemic` |" in card
    assert "| min_grasp_q | 0 |" in card and "| retry_exclusion_radius | 0.015 |" in card  # the decision's settings
    loaded = UncGraspPolicy.from_pretrained(str(pull_checkpoint(staged)))
    for (name, a), (_, b) in zip(policy.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert torch.equal(a, b), name
    assert (staged / "policy_preprocessor.json").is_file()


def test_cli_stages_and_pushes_against_the_stand_in_hub(hub, checkpoint, dataset_root, tmp_path, monkeypatch, capsys):
    from test_cli import exit_code

    from lerobot_uncgrasp.scripts.uncgrasp_hub import main

    monkeypatch.setenv("HF_TOKEN", "hf_standin_token")
    assert exit_code(main, ["stage-checkpoint", f"--checkpoint={checkpoint}", "--repo_id=user/p", f"--out_dir={tmp_path / 'out'}"]) == 0
    assert (tmp_path / "out" / "README.md").is_file() and (tmp_path / "out" / "model.safetensors").is_file()
    metrics = tmp_path / "m.json"
    metrics.write_text(json.dumps({"clearing_rate": 0.92}))
    assert exit_code(main, [f"--endpoint={hub.endpoint}", "--command=push-checkpoint", f"--checkpoint={checkpoint}",
                            "--repo_id=user/p", f"--metrics={metrics}"]) == 0
    assert exit_code(main, ["push-dataset", f"--endpoint={hub.endpoint}", f"--root={dataset_root}", "--repo_id=user/grasps"]) == 0
    assert json.loads(hub.repos[("model", "user/p")]["metrics.json"]) == {"clearing_rate": 0.92}
    assert "meta/info.json" in hub.repos[("dataset", "user/grasps")]
    assert exit_code(main, ["pull-checkpoint", f"--repo_id={tmp_path / 'out'}"]) == 0
    assert capsys.readouterr().out.strip().endswith(str(tmp_path / "out"))
    assert exit_code(main, ["push-checkpoint", "--repo_id=user/p"]) == 2  # no --checkpoint
    assert "needs --checkpoint" in capsys.readouterr().err


# ----------------------------------------------------------------------------- bounded Hub calls
@pytest.fixture
def silent(monkeypatch):
    import huggingface_hub.constants as hf_constants

    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)
    server = SilentServer()
    previous = set_hub_limits(HubLimits(connect_s=0.3, read_s=0.3, deadline_s=2.0, retries=1, backoff_s=0.05))
    yield server
    set_hub_limits(previous)
    server.close()


def finishes(fn, limit_s: float = 30.0):
    """Run fn in a thread; the error it raised. A hang guard, not a timing assertion: a call that
    does not return within `limit_s` (10x its deadline) fails the test instead of hanging the suite."""
    box = {}

    def run():
        try:
            fn()
        except BaseException as e:
            box["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(limit_s)
    assert not t.is_alive(), "the Hub call hung"
    return box.get("error")


@pytest.mark.parametrize("operation", ["push-checkpoint", "push-dataset", "pull-checkpoint", "pull-dataset"])
def test_a_hub_that_accepts_and_never_answers_gives_up_with_the_endpoint_named(silent, checkpoint, dataset_root, tmp_path, operation):
    from huggingface_hub import HfApi

    api = HfApi(endpoint=silent.endpoint, token="hf_x")
    calls = {
        "push-checkpoint": lambda: push_checkpoint(checkpoint, "user/p", tmp_path / "s", api=api),
        "push-dataset": lambda: push_dataset(dataset_root, "user/d", tmp_path / "s", api=api),
        "pull-checkpoint": lambda: pull_checkpoint("user/p", api=api),
        "pull-dataset": lambda: pull_dataset("user/d", api=api),
    }
    error = finishes(calls[operation])
    assert isinstance(error, HubUnavailable), repr(error)
    message = str(error)
    assert silent.endpoint in message and "local data is untouched" in message and "\n" not in message
    assert silent.held  # it did connect: the bound is the read timeout / deadline, not a refused connection


def test_a_refused_connection_is_retried_then_reported_in_one_line(monkeypatch, checkpoint, tmp_path):
    import socket

    import huggingface_hub.constants as hf_constants
    from huggingface_hub import HfApi

    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)
    with socket.socket() as s:  # a port that was free a moment ago: nothing listens on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    previous = set_hub_limits(HubLimits(connect_s=0.5, read_s=0.5, deadline_s=10, retries=2, backoff_s=0.01))
    try:
        error = finishes(lambda: push_checkpoint(checkpoint, "user/p", tmp_path / "s", api=HfApi(endpoint=f"http://127.0.0.1:{port}")))
    finally:
        set_hub_limits(previous)
    assert isinstance(error, HubUnavailable) and f"127.0.0.1:{port}" in str(error)
    assert "after 3 tries" in str(error) and "Connection refused" in str(error) and "\n" not in str(error)


def test_an_outage_longer_than_hfapi_retries_is_bridged_by_the_bounded_retry(hub, api, checkpoint, tmp_path):
    hub.drop_commits = 6  # HfApi gives up after its 5 retries; one more try of ours gets through
    previous = set_hub_limits(HubLimits(connect_s=5, read_s=10, deadline_s=60, retries=1, backoff_s=0))
    try:
        push_checkpoint(checkpoint, "user/policy", tmp_path / "stage", api=api)
    finally:
        set_hub_limits(previous)
    assert hub.commits == 1 and hub.repos[("model", "user/policy")] == tree(tmp_path / "stage")


def test_offline_mode_is_named_not_retried(checkpoint, tmp_path, monkeypatch):
    import huggingface_hub.constants as hf_constants
    from huggingface_hub import HfApi

    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", True)
    with pytest.raises(HubUnavailable, match="HF_HUB_OFFLINE"):
        push_checkpoint(checkpoint, "user/p", tmp_path / "s", api=HfApi(endpoint="http://127.0.0.1:9"))


def test_cli_reports_a_silent_hub_and_a_corrupt_checkpoint_in_one_line_with_exit_1(silent, checkpoint, tmp_path, capsys):
    from test_cli import exit_code

    from lerobot_uncgrasp.scripts.uncgrasp_hub import main

    pull = ["pull-checkpoint", f"--endpoint={silent.endpoint}", "--repo_id=user/p"]
    assert finishes(lambda: pytest.fail("unreachable") if exit_code(main, pull) != 1 else None) is None
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # after the retry warnings: the one-line error
    assert last.startswith("uncgrasp-hub pull-checkpoint: error:") and silent.endpoint in last and "Traceback" not in err
    model = find_pretrained_model(checkpoint) / "model.safetensors"
    model.write_bytes(model.read_bytes()[:-7])  # truncated
    assert exit_code(main, ["stage-checkpoint", f"--checkpoint={checkpoint}", "--repo_id=user/p", f"--out_dir={tmp_path / 'out'}"]) == 1
    err = capsys.readouterr().err
    assert str(model) in err and "truncated or corrupt" in err and not (tmp_path / "out").exists()


def test_staging_refuses_nan_weights_and_broken_json_naming_the_file(checkpoint, tmp_path):
    from lerobot_uncgrasp.hub.verify import CheckpointError

    src = find_pretrained_model(checkpoint)
    save_file({"actor.weight": torch.tensor([[1.0, float("nan")]])}, str(src / "model.safetensors"))
    with pytest.raises(CheckpointError, match=r"model\.safetensors: tensor 'actor.weight' holds 1 NaN"):
        stage_checkpoint(checkpoint, tmp_path / "out", "user/p")
    save_file({"actor.weight": torch.ones(2, 2)}, str(src / "model.safetensors"))
    (src / "policy_preprocessor.json").write_text('{"name": "policy_preprocessor", "steps": [')
    with pytest.raises(CheckpointError, match=r"policy_preprocessor\.json: not valid JSON"):
        stage_checkpoint(checkpoint, tmp_path / "out", "user/p")


def test_a_missing_local_checkpoint_is_reported_as_a_missing_folder(tmp_path):
    missing = tmp_path / "outputs" / "train" / "run" / "checkpoints" / "last" / "pretrained_model"
    with pytest.raises(FileNotFoundError, match="no such folder"):
        pull_checkpoint(str(missing))
    with pytest.raises(FileNotFoundError, match="no such folder"):
        pull_checkpoint("./run_that_was_never_trained")


def test_a_fine_tune_is_staged_without_the_local_folder_of_its_base(checkpoint, tmp_path):
    """A `lerobot-train --policy.path=FOLDER` run names its base by the publisher's local folder in
    config.json and train_config.json: staged, that path is null; a base named by a Hub repo id stays."""
    src = find_pretrained_model(checkpoint)
    base = tmp_path / "runs" / "base" / "pretrained_model"
    base.mkdir(parents=True)
    for name, repo_base in (("config.json", str(base)), ("train_config.json", "user/base-policy")):
        cfg = json.loads((src / name).read_text())
        if name == "config.json":
            cfg["pretrained_path"] = repo_base
        else:
            cfg["policy"] = {"type": "uncgrasp", "pretrained_path": repo_base}
        (src / name).write_text(json.dumps(cfg))
    staged = stage_checkpoint(checkpoint, tmp_path / "stage", "user/fine-tuned")
    assert json.loads((staged / "config.json").read_text())["pretrained_path"] is None
    assert json.loads((staged / "train_config.json").read_text())["policy"]["pretrained_path"] == "user/base-policy"
    assert str(tmp_path) not in "".join(p.read_text() for p in staged.glob("*.json"))


def test_an_online_checkpoint_is_staged_without_its_run_folders_and_names_a_shipped_base_by_repo_id(checkpoint, tmp_path):
    """uncgrasp-online writes its run's `output_dir`, the pretraining frames' `offline_dataset_root` and the
    base policy's folder into online_config.json: staged, the folders are null and a shipped base is its repo id."""
    from lerobot_uncgrasp.hub.shipped import SHIPPED_CHECKPOINTS, SHIPPED_OFFLINE_MV_96_14K, shipped_dir

    src = find_pretrained_model(checkpoint)
    frames = tmp_path / "runs" / "frames"
    frames.mkdir(parents=True)
    shipped_base = shipped_dir() / SHIPPED_CHECKPOINTS[SHIPPED_OFFLINE_MV_96_14K]
    online = {"output_dir": str(tmp_path / "runs" / "online"), "offline_dataset_root": str(frames), "offline_fraction": 0.5,
              "policy": {"type": "uncgrasp", "pretrained_path": str(shipped_base)}}
    (src / "online_config.json").write_text(json.dumps(online))
    staged = json.loads((stage_checkpoint(checkpoint, tmp_path / "stage", "user/online") / "online_config.json").read_text())
    assert staged["output_dir"] is None and staged["offline_dataset_root"] is None and staged["offline_fraction"] == 0.5
    assert staged["policy"]["pretrained_path"] == SHIPPED_OFFLINE_MV_96_14K


def test_no_shipped_checkpoint_names_a_folder_of_the_machine_that_made_it():
    from lerobot_uncgrasp.hub.shipped import SHIPPED_CHECKPOINTS, shipped_dir

    def strings(value):
        if isinstance(value, dict):
            for v in value.values():
                yield from strings(v)
        elif isinstance(value, list):
            for v in value:
                yield from strings(v)
        elif isinstance(value, str):
            yield value

    for folder in SHIPPED_CHECKPOINTS.values():
        for path in [shipped_dir() / folder / name for name in ("config.json", "train_config.json", "online_config.json")]:
            if not path.is_file():
                continue
            config = json.loads(path.read_text())
            local = [s for s in strings(config) if s.startswith(("/", "outputs/", "pretrained/"))]
            assert not local, (path, local)
            assert config.get("output_dir") is None and config.get("offline_dataset_root") is None, path
