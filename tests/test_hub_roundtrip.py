"""A user's way to a pretrained policy: a Hub repo id through `UncGraspPolicy.from_pretrained`, the
processors, `uncgrasp-eval --policy.path` and `lerobot-eval --policy.path`, and `LeRobotDataset(<repo id>)`,
against the Hub STAND-IN (`hub_standin.StandInHub` on 127.0.0.1, made huggingface_hub's endpoint here);
and the fallback to the copy shipped in `pretrained/` when the Hub cannot serve a shipped repo id
(offline, refused, silent, no such repo). Shipped folders are written in tmp_path (UNCGRASP_PRETRAINED_DIR),
read-only, under the table's real names; `test_the_shipped_checkpoints_in_the_repository` checks the real ones."""

from __future__ import annotations

import json
import logging
import socket
import stat
from pathlib import Path

import numpy as np
import pytest
import torch
from checkpoints import save_untrained_checkpoint
from hub_standin import SilentServer, StandInHub
from test_cli import exit_code

from lerobot_uncgrasp.hub.limits import HubLimits, HubUnavailable, set_hub_limits
from lerobot_uncgrasp.hub.shipped import SHIPPED_CHECKPOINTS, SHIPPED_MARKER, ShippedCheckpointMissing
from lerobot_uncgrasp.hub.sync import folder_fingerprint

H, W = 24, 32
TINY_ENV = dict(task="hard", num_objects=2, max_attempts=2, camera_width=160, camera_height=120, map_height=H, map_width=W)
SHIPPED_ID, SHIPPED_FOLDER = next(iter(SHIPPED_CHECKPOINTS.items()))
SHIPPED_LOGGER = "lerobot_uncgrasp.hub.shipped"


def tiny_config():
    from lerobot_uncgrasp.policy import UncGraspConfig

    return UncGraspConfig(map_height=H, map_width=W, device="cpu", trunk_channels=[8, 8], trunk_blocks=1, head_hidden=8)


def same_weights(a, b) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def is_read_only(folder: Path) -> bool:
    return all(not (f.stat().st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH)) for f in [folder, *folder.iterdir()])


def set_read_only(folder: Path, read_only: bool) -> None:
    for f in folder.iterdir():
        f.chmod(stat.S_IRUSR | stat.S_IRGRP | (0 if read_only else stat.S_IWUSR))
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR | (0 if read_only else stat.S_IWUSR))


@pytest.fixture
def hf_cache(tmp_path, monkeypatch):
    """huggingface_hub's cache in tmp_path, offline as the test session is (HF_HUB_OFFLINE=1)."""
    import huggingface_hub.constants as hf_constants

    cache = tmp_path / "hf_cache"
    monkeypatch.setattr(hf_constants, "HF_HUB_CACHE", str(cache))
    return cache


@pytest.fixture
def hub(hf_cache, monkeypatch):
    """The stand-in as huggingface_hub's default endpoint (as HF_ENDPOINT would make it), online."""
    import huggingface_hub.constants as hf_constants

    server = StandInHub().start()
    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)
    monkeypatch.setattr(hf_constants, "ENDPOINT", server.endpoint)
    monkeypatch.setattr(hf_constants, "HUGGINGFACE_CO_URL_TEMPLATE", server.endpoint + "/{repo_id}/resolve/{revision}/{filename}")
    monkeypatch.setenv("HF_TOKEN", "hf_standin_token")
    yield server
    server.stop()


@pytest.fixture
def shipped(tmp_path, monkeypatch):
    """An untrained checkpoint as the shipped copy of the table's first repo id, its files read-only."""
    root = tmp_path / "pretrained"
    folder = save_untrained_checkpoint(tiny_config(), root / SHIPPED_FOLDER)
    (folder / "README.md").write_text("---\nlibrary_name: lerobot\n---\n# shipped\n")
    monkeypatch.setenv("UNCGRASP_PRETRAINED_DIR", str(root))
    set_read_only(folder, True)
    yield folder
    set_read_only(folder, False)  # so that tmp_path can be removed


@pytest.fixture
def quick_limits():
    previous = set_hub_limits(HubLimits(connect_s=0.5, read_s=0.5, deadline_s=3, retries=1, backoff_s=0.01))
    yield
    set_hub_limits(previous)


def fallback_lines(caplog, repo_id: str) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == SHIPPED_LOGGER and repo_id in r.getMessage()]


def push_tiny_checkpoint(hub: StandInHub, tmp_path: Path, repo_id: str) -> Path:
    from lerobot_uncgrasp.scripts.uncgrasp_hub import main

    ckpt = save_untrained_checkpoint(tiny_config(), tmp_path / "trained" / "pretrained_model")
    assert exit_code(main, ["push-checkpoint", f"--endpoint={hub.endpoint}", f"--checkpoint={ckpt}", f"--repo_id={repo_id}"]) == 0
    return ckpt


# ----------------------------------------------------------------------------- from the Hub (stand-in)
def test_policy_and_processors_load_a_repo_id_pushed_to_the_stand_in(hub, tmp_path, hf_cache):
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_uncgrasp.policy import UncGraspPolicy

    ckpt = push_tiny_checkpoint(hub, tmp_path, "user/tiny-policy")
    policy = UncGraspPolicy.from_pretrained("user/tiny-policy")
    assert same_weights(policy, UncGraspPolicy.from_pretrained(str(ckpt)))
    assert "GET /user/tiny-policy/resolve/0000000000000000000000000000000000000001/model.safetensors" in hub.requests
    assert list(hf_cache.glob("models--user--tiny-policy/snapshots/*/model.safetensors"))
    pre, post = make_pre_post_processors(policy.config, pretrained_path="user/tiny-policy")  # LeRobot's factory
    sanitize = [s for s in pre.steps if type(s).__name__ == "UncGraspSanitizeMapsStep"]
    assert sanitize and (sanitize[0].map_height, sanitize[0].map_width) == (H, W)
    batch = pre({"observation.images.color": torch.rand(3, H, W), "observation.height": torch.zeros(1, H, W),
                 "observation.valid_mask": torch.ones(1, H, W)})
    assert post(policy.select_action(batch)).shape == (1, 5)


def test_an_unknown_repo_id_is_not_found_and_not_replaced(hub):
    from huggingface_hub.errors import RepositoryNotFoundError

    from lerobot_uncgrasp.policy import UncGraspPolicy

    with pytest.raises(RepositoryNotFoundError, match="user/never-pushed"):
        UncGraspPolicy.from_pretrained("user/never-pushed")


def test_lerobot_dataset_loads_a_grasp_dataset_pushed_to_the_stand_in(hub, tmp_path):
    from lerobot.datasets import LeRobotDataset

    from lerobot_uncgrasp.scripts.uncgrasp_hub import main

    root = tmp_path / "recorded"
    feats = {"observation.height": {"dtype": "float32", "shape": (1, 4, 4), "names": None},
             "action": {"dtype": "float32", "shape": (5,), "names": ["x", "y", "z", "alpha", "beta"]},
             "next.reward": {"dtype": "float32", "shape": (1,), "names": None}}
    ds = LeRobotDataset.create("user/grasps", fps=1, root=root, features=feats, use_videos=False)
    for episode in range(2):
        for i in range(3):
            ds.add_frame({"observation.height": np.full((1, 4, 4), episode + i / 10, np.float32),
                          "action": np.arange(5, dtype=np.float32) + i, "next.reward": np.array([i % 2], np.float32),
                          "task": "ucb/epistemic/cosine"})
        ds.save_episode()
    ds.finalize()
    assert exit_code(main, ["push-dataset", f"--endpoint={hub.endpoint}", f"--root={root}", "--repo_id=user/grasps"]) == 0
    assert hub.tags[("dataset", "user/grasps")] == ["v3.0"]

    pulled = LeRobotDataset("user/grasps", root=tmp_path / "downloaded")  # an empty root: LeRobot downloads into it
    assert "GET /api/datasets/user/grasps/refs" in hub.requests  # LeRobot asked for the version tag
    assert pulled.num_episodes == 2 and len(pulled) == 6
    for index in (0, 4):
        frame, source = pulled[index], LeRobotDataset("user/grasps", root=root)[index]
        for key in ("observation.height", "action", "next.reward"):
            assert torch.equal(frame[key], source[key]), key
    assert frame["task"] == "ucb/epistemic/cosine"


def test_lerobot_eval_runs_a_policy_repo_id_from_the_stand_in(hub, tmp_path):
    """`lerobot-eval`'s console-script entry (`lerobot.scripts.lerobot_eval.main`, in this process, so the
    stand-in is huggingface_hub's endpoint as HF_ENDPOINT would make it) on the twin env `uncgrasp_bin`:
    LeRobot downloads config.json from the stand-in, our policy and processor loaders the rest of the repo."""
    from lerobot.scripts.lerobot_eval import main

    push_tiny_checkpoint(hub, tmp_path, "user/eval-policy")
    out = tmp_path / "eval"
    args = ["--policy.path=user/eval-policy", "--policy.device=cpu", "--env.type=uncgrasp_bin",
            *[f"--env.{k}={v}" for k, v in TINY_ENV.items()], "--eval.n_episodes=1", "--eval.batch_size=1",
            f"--output_dir={out}"]
    assert exit_code(main, args) == 0
    assert "pc_success" in json.dumps(json.loads((out / "eval_info.json").read_text()))
    assert "GET /user/eval-policy/resolve/main/config.json" in hub.requests  # LeRobot's own config download
    assert any(r.startswith("GET /api/models/user/eval-policy/revision/") for r in hub.requests)  # our snapshot


# ----------------------------------------------------------------------------- the shipped copy
def _unreachable(kind: str, monkeypatch, request):
    """Make the Hub unreachable in one of the ways a user meets: offline mode, a refused connection,
    a Hub that accepts and never answers, a Hub without the repo."""
    import huggingface_hub.constants as hf_constants

    if kind == "offline":
        monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", True)
        return ["HF_HUB_OFFLINE"]
    monkeypatch.setattr(hf_constants, "HF_HUB_OFFLINE", False)
    if kind == "refused":
        with socket.socket() as s:  # a port that was free a moment ago: nothing listens on it
            s.bind(("127.0.0.1", 0))
            endpoint = f"http://127.0.0.1:{s.getsockname()[1]}"
    elif kind == "silent":
        server = SilentServer()
        request.addfinalizer(server.close)
        endpoint = server.endpoint
    else:  # a Hub that is up and does not hold the repo (the project has not published it there)
        server = StandInHub().start()
        request.addfinalizer(server.stop)
        endpoint = server.endpoint
    monkeypatch.setattr(hf_constants, "ENDPOINT", endpoint)
    monkeypatch.setattr(hf_constants, "HUGGINGFACE_CO_URL_TEMPLATE", endpoint + "/{repo_id}/resolve/{revision}/{filename}")
    # The log line names the Hub that failed, and how.
    return [endpoint, {"refused": "Connection refused", "silent": "", "no_such_repo": f"has no model repo {SHIPPED_ID}"}[kind]]


@pytest.mark.parametrize("kind", ["offline", "refused", "silent", "no_such_repo"])
def test_a_shipped_repo_id_falls_back_to_the_shipped_copy_and_says_so(kind, shipped, hf_cache, quick_limits, monkeypatch,
                                                                     request, caplog):
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_uncgrasp.policy import UncGraspPolicy

    reasons = _unreachable(kind, monkeypatch, request)
    before = folder_fingerprint(shipped)
    with caplog.at_level(logging.WARNING, logger=SHIPPED_LOGGER):
        policy = UncGraspPolicy.from_pretrained(SHIPPED_ID)
        pre, post = make_pre_post_processors(policy.config, pretrained_path=SHIPPED_ID)
    # It loaded from read-only files and wrote nothing there (root ignores the modes: the fingerprint tells).
    assert is_read_only(shipped) and folder_fingerprint(shipped) == before
    set_read_only(shipped, False)
    assert same_weights(policy, UncGraspPolicy.from_pretrained(str(shipped)))
    lines = fallback_lines(caplog, SHIPPED_ID)
    assert len(lines) == 1 and str(shipped) in lines[0] and "\n" not in lines[0]
    assert all(reason in lines[0] for reason in reasons), (lines[0], reasons)
    batch = pre({"observation.images.color": torch.rand(3, H, W), "observation.height": torch.zeros(1, H, W),
                 "observation.valid_mask": torch.ones(1, H, W)})
    assert post(policy.select_action(batch)).shape == (1, 5)


def test_a_repo_id_that_is_not_shipped_is_not_replaced_offline(shipped, hf_cache):
    from lerobot_uncgrasp.policy import UncGraspPolicy

    with pytest.raises(HubUnavailable, match="HF_HUB_OFFLINE"):
        UncGraspPolicy.from_pretrained("user/my-own-policy")


def test_a_missing_shipped_copy_names_the_folder_and_the_hub_error(tmp_path, hf_cache, monkeypatch):
    from lerobot_uncgrasp.policy import UncGraspPolicy

    monkeypatch.setenv("UNCGRASP_PRETRAINED_DIR", str(tmp_path / "pretrained"))
    with pytest.raises(ShippedCheckpointMissing) as error:
        UncGraspPolicy.from_pretrained(SHIPPED_ID)
    message = str(error.value)
    assert SHIPPED_ID in message and str(tmp_path / "pretrained" / SHIPPED_FOLDER) in message and "HF_HUB_OFFLINE" in message


def test_a_hub_holding_the_shipped_repo_id_wins_over_the_shipped_copy(hub, shipped, tmp_path, caplog):
    from lerobot_uncgrasp.policy import UncGraspPolicy

    pushed = push_tiny_checkpoint(hub, tmp_path, SHIPPED_ID)  # another untrained policy: other weights
    with caplog.at_level(logging.WARNING, logger=SHIPPED_LOGGER):
        policy = UncGraspPolicy.from_pretrained(SHIPPED_ID)
    assert same_weights(policy, UncGraspPolicy.from_pretrained(str(pushed)))
    assert not same_weights(policy, UncGraspPolicy.from_pretrained(str(shipped)))
    assert fallback_lines(caplog, SHIPPED_ID) == []


def test_uncgrasp_eval_runs_the_shipped_repo_id_offline(shipped, hf_cache, tmp_path, capfd):
    from lerobot_uncgrasp.scripts.uncgrasp_eval import main

    out = tmp_path / "eval"
    args = [f"--policy.path={SHIPPED_ID}", "--scene_seeds=[900002]", *[f"--env.{k}={v}" for k, v in TINY_ENV.items()],
            f"--output_dir={out}", "--progress=false"]
    assert exit_code(main, args) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["attempts"] >= 1 and metrics["policy_path"] == SHIPPED_ID
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if "using the copy shipped with uncgrasp" in line]
    assert len(lines) == 1 and SHIPPED_ID in lines[0] and str(shipped) in lines[0]


def test_uncgrasp_online_and_hub_pull_take_the_shipped_repo_id_offline(shipped, hf_cache, tmp_path, capsys):
    """`uncgrasp-online --policy.path=<shipped id>` (its config, as its entry receives it: the typed policy
    flags over the shipped checkpoint's config, `pretrained_path` the local folder its learners and
    processors load from) and `uncgrasp-hub pull-checkpoint`, offline."""
    from test_cli import parsed

    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.scripts.uncgrasp_hub import main

    cfg = parsed(OnlineConfig, [f"--policy.path={SHIPPED_ID}", "--policy.ucb_schedule=cosine", f"--output_dir={tmp_path}",
                                "--env.type=uncgrasp_bin", f"--env.map_height={H}", f"--env.map_width={W}"])
    assert Path(cfg.policy.pretrained_path) == shipped and cfg.policy.ucb_schedule == "cosine"
    assert (cfg.policy.map_height, cfg.policy.map_width) == (H, W)
    assert exit_code(main, ["pull-checkpoint", f"--repo_id={SHIPPED_ID}"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(shipped)


def test_cached_shipped_copies_serve_lerobots_own_loading_offline(shipped, hf_cache, caplog):
    """What `lerobot-eval --policy.path=<shipped id>` does before any uncgrasp code runs (LeRobot's
    `PreTrainedConfig.from_pretrained`, then `make_policy` and `make_pre_post_processors`), offline,
    after `uncgrasp-hub cache-shipped`; a second cache-shipped leaves the cache as it is."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.policy import UncGraspPolicy
    from lerobot_uncgrasp.scripts.uncgrasp_hub import main

    with pytest.raises(Exception, match="local cache|outgoing traffic"):  # before: LeRobot's config download has nothing to serve
        PreTrainedConfig.from_pretrained(SHIPPED_ID)
    assert exit_code(main, ["cache-shipped"]) == 0
    (snapshot,) = hf_cache.glob(f"models--{SHIPPED_ID.replace('/', '--')}/snapshots/*")
    assert (snapshot / SHIPPED_MARKER).is_file() and (snapshot / "model.safetensors").read_bytes() == (
        shipped / "model.safetensors").read_bytes()
    assert (snapshot / "model.safetensors").stat().st_mode & stat.S_IWUSR  # copied bytes, not the read-only modes
    cfg = PreTrainedConfig.from_pretrained(SHIPPED_ID)
    assert cfg.type == "uncgrasp" and cfg.map_height == H
    with caplog.at_level(logging.WARNING, logger=SHIPPED_LOGGER):
        policy = make_policy(cfg, env_cfg=UncGraspBinEnvConfig(**TINY_ENV))  # as lerobot-eval calls it
        make_pre_post_processors(cfg, pretrained_path=SHIPPED_ID)
    set_read_only(shipped, False)
    assert same_weights(policy, UncGraspPolicy.from_pretrained(str(shipped)))
    lines = fallback_lines(caplog, SHIPPED_ID)
    assert len(lines) == 1 and str(snapshot) in lines[0]
    repo_dir = hf_cache / f"models--{SHIPPED_ID.replace('/', '--')}"
    assert exit_code(main, ["cache-shipped"]) == 0
    assert list(repo_dir.glob("snapshots/*")) == [snapshot]  # unchanged copy: nothing rewritten
    (shipped / "README.md").write_text("---\nlibrary_name: lerobot\n---\n# retrained\n")  # a new shipped version
    assert exit_code(main, ["cache-shipped"]) == 0
    (newer,) = repo_dir.glob("snapshots/*")
    assert newer != snapshot and "retrained" in (newer / "README.md").read_text()
    downloaded = repo_dir / "snapshots" / ("f" * 40)  # a revision huggingface_hub downloaded from a Hub
    downloaded.mkdir()
    (repo_dir / "refs" / "main").write_text("f" * 40)
    assert exit_code(main, ["cache-shipped"]) == 0
    assert (repo_dir / "refs" / "main").read_text() == "f" * 40 and newer.is_dir()


# ----------------------------------------------------------------------------- the real table
@pytest.mark.parametrize("repo_id", sorted(SHIPPED_CHECKPOINTS))
def test_the_shipped_checkpoints_in_the_repository(repo_id, hf_cache, monkeypatch, caplog):
    """Every folder of the table, as committed: a verified checkpoint with its model card, at most
    15 MB, loaded offline by its repo id. Skipped while the folder is not in the checkout."""
    from lerobot_uncgrasp.hub import shipped
    from lerobot_uncgrasp.hub.shipped import shipped_dir
    from lerobot_uncgrasp.hub.verify import verify_pretrained_model
    from lerobot_uncgrasp.policy import UncGraspPolicy

    monkeypatch.delenv("UNCGRASP_PRETRAINED_DIR", raising=False)
    # The line is said once per process, and another test in this worker (the demo) may have loaded it.
    monkeypatch.setattr(shipped, "_said", set())
    folder = shipped_dir() / SHIPPED_CHECKPOINTS[repo_id]
    if not folder.is_dir():
        pytest.skip(f"{folder} is not in this checkout yet")
    verify_pretrained_model(folder)
    card = (folder / "README.md").read_text()
    assert card.startswith("---") and "library_name: lerobot" in card
    assert sum(f.stat().st_size for f in folder.rglob("*") if f.is_file()) <= 15 * 2**20
    with caplog.at_level(logging.WARNING, logger=SHIPPED_LOGGER):
        policy = UncGraspPolicy.from_pretrained(repo_id)
    assert policy.config.critic == ("qr" if "-qr" in repo_id else "mv") and policy.config.ensemble_size == 3
    assert len(fallback_lines(caplog, repo_id)) == 1


def test_every_shipped_checkpoint_travels_with_a_wheel():
    """A wheel installs `pretrained/` as `share/uncgrasp/pretrained` (pyproject's data-files), where
    `data_dir("pretrained")` finds it: each folder of the table needs its line there, or the Hub fallback
    of an installed package has nothing to fall back to."""
    import tomllib

    root = Path(__file__).resolve().parents[1]
    data_files = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["data-files"]
    for folder in SHIPPED_CHECKPOINTS.values():
        assert data_files.get(f"share/uncgrasp/pretrained/{folder}") == [f"pretrained/{folder}/*"], folder
