"""Drive the cell (real or twin) with a policy, write grasp episodes (`uncgrasp-record`: `scripts/uncgrasp_record.py`).

    uncgrasp-record --robot.type=franka_suction_cell_sim --policy.path=outputs/train/x/checkpoints/last/pretrained_model \\
        --repo_id=user/grasps --num_bins=2 --policy.uncertainty=epistemic --policy.ucb_schedule=cosine
    uncgrasp-record --robot.type=franka_suction_cell --robot.robot_ip=172.16.0.2 --policy.path=user/uncgrasp-policy \\
        --repo_id=user/real_grasps --operator_labels=true --push_to_hub=true --sync_every_min=10

How the policy explores is its own config's (`--policy.exploration/uncertainty/ucb_ratio/ucb_schedule`,
a cosine delta decaying over `--policy.ucb_schedule_steps` attempts); `--explore=false` acts greedily.

One LeRobot episode is one bin, one frame one grasp attempt, written with the crash-safe
`lerobot_uncgrasp.datasets.episodes.GraspEpisodeWriter` (color and height maps, valid mask, optional raw
color and depth, action, reward, done, the chosen pixel, Q and uncertainty). The cell (camera
intrinsics, hand-eye calibration, workspace) goes into `meta/uncgrasp_cell.json` of the dataset.
With `operator_labels`, after every grasp the operator confirms or overrides the automatic success
label from the keyboard (s = success, f = failure, Enter = keep, q = keep and stop); the key source
is a plain callable, so anything (a test, a foot pedal) can stand in for the terminal.

Why not `lerobot-record` (checked against lerobot 0.6.1): it is teleoperation-only (its config
refuses to run without `--teleop.type`; policies go to `lerobot-rollout`), runs a fixed-fps loop
that writes one observation + action frame per control tick, and has no place for a reward, a
done flag or the policy's outputs, whereas a grasp primitive is one 10-20 s `send_action` whose
result is a reward. Plugin discovery does find `--robot.type=franka_suction_cell[_sim]`, but both
`lerobot-record` and `lerobot-rollout` turn `robot.observation_features` into dataset features with
`hw_to_dataset_features`, which takes every tuple-shaped feature for a camera and refuses the
(1, H, W) height and mask maps ("Expected a 3-tuple (H, W, C)"), so neither gets to a first grasp.
To run a policy on the cell through LeRobot's own tools use `lerobot-eval --env.type=uncgrasp_cell
--env.robot.type=...` (see `lerobot_uncgrasp.robot.env`); to record grasp episodes use this command.
"""

from __future__ import annotations

import json
import logging
import select
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig
from lerobot.robots.config import RobotConfig
from tqdm import tqdm

import lerobot_uncgrasp.robot.config  # noqa: F401  (registers the cell robots with draccus)
from lerobot_uncgrasp.cell.grasp import GraspRefused
from lerobot_uncgrasp.hub.cards import CELL_METADATA
from lerobot_uncgrasp.robot.observation import observation_to_maps

logger = logging.getLogger(__name__)

KeySource = Callable[[str], str | None]  # prompt -> the key the operator pressed (None: no answer)


@dataclass
class RecordGraspsConfig:
    robot: RobotConfig
    # `--policy.path=`: a `pretrained_model` folder, a training run folder, or a Hub repo id of an
    # uncgrasp policy; `--policy.<field>=` flags (e.g. `--policy.ucb_ratio=2`) apply on top of its config.
    policy: PreTrainedConfig | None = None
    policy_path: str = ""  # set from --policy.path
    repo_id: str = "local/uncgrasp_grasps"
    # Dataset folder; None: $HF_LEROBOT_HOME/<repo_id>. An existing one is appended to (resumed).
    root: str | None = None
    num_bins: int = 1
    attempts_per_bin: int = 25  # the paper's episode: 25 attempts or a clear bin
    # false: act greedily (argmax Q with the mean action) instead of exploring as the policy says.
    explore: bool = True
    # Ask the operator to confirm or override every success label.
    operator_labels: bool = False
    # Hub: push the dataset at the end, and/or sync it in the background every M minutes (0: off).
    push_to_hub: bool = False
    sync_every_min: float = 0.0
    private: bool = False
    device: str = "cpu"
    # Live view in Rerun (`lerobot_uncgrasp.viz.live_view`): per attempt the maps, the reward and
    # uncertainty maps, the chosen grasp and the success rate. `display_path=<x>.rrd` saves a recording,
    # `display_ip` + `display_port` stream to a viewer there; neither: a spawned viewer, or where there
    # is no screen a recording saved as `<root>.live.rrd` beside the dataset (outside it: never pushed).
    display_data: bool = False
    display_path: str | None = None
    display_ip: str | None = None
    display_port: int | None = None

    def __post_init__(self):
        path = parser.get_path_arg("policy")
        if path:
            from lerobot_uncgrasp.cli import policy_config_from_path
            from lerobot_uncgrasp.hub.transfer import pull_checkpoint

            self.policy_path = path
            self.policy = policy_config_from_path(str(pull_checkpoint(path)))
        if self.num_bins < 1 or self.attempts_per_bin < 1:
            raise ValueError("num_bins and attempts_per_bin must be at least 1")
        if self.display_data:
            from lerobot_uncgrasp.viz.live_view import check_display_args

            check_display_args(self.display_path, self.display_ip, self.display_port)

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]


def terminal_keys(prompt: str, timeout_s: float | None = None) -> str | None:
    """One line from the terminal (None after `timeout_s`, or without a terminal)."""
    print(prompt, end=" ", flush=True)
    if not sys.stdin or not sys.stdin.isatty():
        print("(no terminal: keeping the automatic label)")
        return None
    ready, _, _ = select.select([sys.stdin], [], [], timeout_s)
    return sys.stdin.readline().strip() if ready else None


def operator_label(auto_success: bool, keys: KeySource, what: str) -> tuple[bool, bool]:
    """(final success label, stop requested) from the operator's key; Enter/None keeps the automatic one."""
    auto = "success" if auto_success else "failure"
    while True:
        key = keys(f"[{what}] vacuum says {auto}. s=success f=failure Enter=keep q=keep+stop:")
        key = (key or "").strip().lower()
        if key in ("", "k"):
            return auto_success, False
        if key in ("s", "y", "1"):
            return True, False
        if key in ("f", "n", "0"):
            return False, False
        if key == "q":
            return auto_success, True
        logger.warning("Unknown key %r", key)


def load_policy(policy_path: str, cfg: RecordGraspsConfig):
    """(policy, preprocessor, postprocessor) from a local folder or a Hub repo id, configured as
    `cfg.policy` says (the checkpoint's config with the --policy.* flags on top) when it is given."""
    import copy

    from lerobot_uncgrasp.hub.transfer import pull_checkpoint
    from lerobot_uncgrasp.online.policies import make_processors
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    path = pull_checkpoint(policy_path)
    policy_cfg = copy.deepcopy(cfg.policy) if cfg.policy is not None else UncGraspConfig.from_pretrained(str(path))
    policy_cfg.device = cfg.device
    policy = UncGraspPolicy.from_pretrained(str(path), config=policy_cfg).to(cfg.device).eval()
    pre, post = make_processors(policy.config, path)
    return policy, pre, post


def _scalar(x, default=float("nan")) -> float:
    if x is None:
        return default
    t = torch.as_tensor(x).reshape(-1)
    return float(t[0]) if t.numel() else default


def write_cell_metadata(root: Path, robot) -> None:
    """The cell the episodes were recorded in (calibration, intrinsics, workspace) into the dataset's meta/."""
    if not (root / "meta").is_dir():
        return
    meta = dict(robot.cell.raw)
    meta["robot_type"] = robot.name
    meta["grid"] = {"height": robot.grid.height, "width": robot.grid.width, "cell_size": robot.grid.cell_size}
    (root / CELL_METADATA).write_text(json.dumps(meta, indent=2, default=str))


def record_grasps(cfg: RecordGraspsConfig, robot=None, policy=None, keys: KeySource | None = None, hub_api=None) -> dict:
    """Run `cfg.num_bins` bins and write them; returns counts. `robot` / `policy` (a tuple of
    policy, pre, post) / `keys` / `hub_api` default to what `cfg` describes."""
    from lerobot.robots.utils import make_robot_from_config
    from lerobot.utils.constants import HF_LEROBOT_HOME

    from lerobot_uncgrasp.datasets.episodes import GraspAttempt, GraspEpisodeWriter

    if not cfg.policy_path and policy is None:
        raise ValueError("Give --policy.path (a pretrained_model folder, a run folder or a Hub repo id)")
    robot = robot if robot is not None else make_robot_from_config(cfg.robot)
    policy, pre, post = policy if policy is not None else load_policy(cfg.policy_path, cfg)
    keys = keys if keys is not None else terminal_keys
    explore = cfg.explore
    root = Path(cfg.root) if cfg.root else HF_LEROBOT_HOME / cfg.repo_id
    with_frames = bool(getattr(robot.config, "include_camera_frames", False))
    policy_grid = getattr(policy.config, "grid", None)
    if policy_grid is not None and policy_grid != robot.grid:  # checked before anything is written
        raise ValueError(f"The policy's maps live on {policy_grid}, the robot's on {robot.grid}: set --robot.map_height/map_width (and the cell) to match")
    writer = _open_writer(
        GraspEpisodeWriter, root, cfg.repo_id, grid_shape=robot.grid.shape,
        camera_shape=robot.camera_shape if with_frames else None, robot_type=robot.name,
    )
    write_lock = threading.Lock()
    sync = None
    if cfg.sync_every_min > 0:
        from lerobot_uncgrasp.hub.sync import HubSync, SyncJob

        job = SyncJob("dataset", root, cfg.repo_id, private=cfg.private, lock=write_lock)
        sync = HubSync([job], every_s=60 * cfg.sync_every_min, api=hub_api).start()

    stats = {"bins": 0, "attempts": 0, "successes": 0, "overridden": 0, "refused": 0, "errors": 0}
    pending = len(writer.pending_attempts)
    if pending:
        logger.warning("Resuming: %d journaled attempts of an unfinished bin are ended as their own bin", pending)
        with write_lock:
            writer.end_episode()
    # --num_bins is the dataset's total: a rerun records only the bins still missing, with the scene
    # seeds and the policy step (the cosine schedule) going on from where the last run stopped.
    bins_before, step0 = writer.num_episodes, writer.num_frames
    last_seed = _last_scene_seed(writer)
    to_record = cfg.num_bins - bins_before
    if bins_before:
        logger.info("Resuming %s: %d of %d bins (%d attempts) already recorded, last scene seed %s; %d to go",
                    root, bins_before, cfg.num_bins, step0, last_seed, max(0, to_record))
    stats["bins_total"] = bins_before
    if to_record <= 0:
        logger.info("Nothing to record: %s already holds %d bins (--num_bins=%d is the total)", root, bins_before, cfg.num_bins)
        if sync is not None:
            stats["synced"] = sync.stop(final_push=True)
        stats["root"] = str(root)
        return stats
    stop = False
    live = None
    if cfg.display_data:  # imported only here: without it a run never imports Rerun
        from lerobot_uncgrasp.viz.live_view import LiveView, live_view_target

        live = LiveView(live_view_target(cfg.display_path, cfg.display_ip, cfg.display_port,
                                         default_path=root.parent / f"{root.name}.live.rrd"))
    robot.connect()
    if bins_before and last_seed >= 0 and hasattr(robot, "reset_bin"):
        robot.reset_bin(last_seed + 1)  # the next bin, never one already recorded
    progress = tqdm(total=to_record * cfg.attempts_per_bin, desc="grasps", unit="grasp")
    try:
        for k in range(to_record):
            b = bins_before + k
            if stop:
                break
            if k > 0:
                if hasattr(robot, "reset_bin"):
                    robot.reset_bin()
                elif keys("Refill the bin, then Enter (q to stop):") == "q":
                    break
            if hasattr(policy, "reset"):
                policy.reset()  # a new bin: the pixels refused in the last one may be fine here
            seed = getattr(robot, "scene_seed", None)
            seed = -1 if seed is None else int(seed)
            for i in range(cfg.attempts_per_bin):
                obs = robot.get_observation()
                if i > 0 and robot.bin_clear(obs):
                    logger.info("Bin %d is clear", b)
                    break
                if hasattr(policy, "set_online_step"):
                    policy.set_online_step(step0 + stats["attempts"])
                maps = observation_to_maps(obs)
                with torch.no_grad():
                    action = policy.select_action(pre(maps.to_policy_batch()), explore=explore)
                sel = dict(policy.last_selection or {})
                if bool(_scalar(sel.get("no_grasp"), 0.0)):
                    reason = (sel.get("reason") or [""])[0]
                    logger.info("Bin %d: no grasp (%s)", b, reason or "nothing graspable left")
                    break
                action = np.asarray(post(action), dtype=np.float32).reshape(-1)[:5]
                if live is not None:
                    live.log_decision(policy, maps, sel, action, step=step0 + stats["attempts"])
                error = False
                try:
                    robot.send_action(action)
                except GraspRefused:
                    stats["refused"] += 1
                    error = True
                    if hasattr(policy, "exclude_pixel") and sel.get("pixel") is not None:
                        policy.exclude_pixel(sel["pixel"][0])  # a refusal moves nothing: never ask for it again
                outcome = robot.last_outcome
                error = error or outcome.error is not None
                success = bool(outcome.success)
                if cfg.operator_labels and outcome.executed:
                    label, stop = operator_label(success, keys, f"bin {b} grasp {i}")
                    stats["overridden"] += int(label != success)
                    success = label
                remaining = int(robot.objects_remaining) if hasattr(robot, "objects_remaining") else -1
                if live is not None:
                    live.log_outcome(success, error=error, note=f"bin {b}" + (f", {remaining} left" if remaining >= 0 else ""))
                last = stop or remaining == 0 or i == cfg.attempts_per_bin - 1
                pixel = sel.get("pixel")
                pixel = np.asarray(torch.as_tensor(pixel).reshape(-1)[:2].cpu(), dtype=np.int64) if pixel is not None else np.zeros(2, np.int64)
                raw_color, raw_depth = (obs.get("observation.images.camera_color"), obs.get("observation.camera_depth")) if with_frames else (None, None)
                writer.add_attempt(GraspAttempt(
                    maps=maps, action=action, success=success, pixel=pixel,
                    q=_scalar(sel.get("q")), uncertainty=_scalar(sel.get("uncertainty")), ucb_ratio=_scalar(sel.get("delta"), 0.0),
                    explore=explore, policy_step=step0 + stats["attempts"], error=error, objects_remaining=remaining, done=last,
                    scene_seed=seed, raw_color=raw_color, raw_depth=raw_depth, task=policy.config.exploration_name(explore),
                ))
                stats["attempts"] += 1
                stats["successes"] += int(success)
                stats["errors"] += int(error)
                progress.update(1)
                progress.set_postfix(success=f"{stats['successes']}/{stats['attempts']}")
                if last:
                    break
            with write_lock:
                if writer.end_episode() is not None:
                    stats["bins"] += 1
                write_cell_metadata(root, robot)
    finally:
        progress.close()
        if live is not None:
            saved = live.close()
            if saved is not None:
                stats["live_view"] = str(saved)
        with write_lock:
            if writer.pending_attempts:
                writer.end_episode()
                stats["bins"] += 1
            write_cell_metadata(root, robot)
        if robot.is_connected:
            robot.disconnect()
        if sync is not None:
            stats["synced"] = sync.stop(final_push=True)
    stats["bins_total"] = writer.num_episodes
    stats["root"] = str(root)
    logger.info("Recorded %s", stats)
    if cfg.push_to_hub and writer.num_episodes > 0:
        import tempfile

        from lerobot_uncgrasp.hub.transfer import push_dataset

        # Bounded (hub.limits): a Hub that does not answer raises HubUnavailable naming it; the
        # recorded bins stay on disk and `uncgrasp-hub push-dataset` can push them later.
        with tempfile.TemporaryDirectory() as tmp:
            stats["pushed"] = push_dataset(root, cfg.repo_id, Path(tmp) / "stage", api=hub_api, private=cfg.private)
    return stats


def _open_writer(writer_class, root: Path, repo_id: str, **kwargs):
    """The episode writer of `root`; when opening it is refused (a dataset of another map size...),
    the `<root>.journal/` folder it made for nothing is removed again."""
    journal = root.parent / f"{root.name}.journal"
    existed = journal.exists()
    try:
        return writer_class(root, repo_id, **kwargs)
    except Exception:
        if not existed and journal.is_dir() and not any(journal.iterdir()):
            journal.rmdir()
        raise


def _last_scene_seed(writer) -> int:
    """The scene seed of the last recorded bin (-1: none, or a cell without seeds)."""
    if writer.num_episodes == 0:
        return -1
    import pyarrow.parquet as pq

    from lerobot_uncgrasp.constants import SCENE_SEED

    seeds = []
    for f in sorted((writer.root / "data").glob("*/*.parquet")):
        column = pq.ParquetFile(f).read(columns=[SCENE_SEED]).column(SCENE_SEED).to_pylist()  # a flat "a.b" name
        seeds.extend(int(v[0] if isinstance(v, list) else v) for v in column)
    return max(seeds) if seeds else -1
