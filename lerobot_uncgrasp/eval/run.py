"""The evaluation protocol on predefined twin scenes (`uncgrasp-eval`: `scripts/uncgrasp_eval.py`).

    uncgrasp-eval --policy.path=<checkpoint>/pretrained_model --env.task=hard \
        --scene_seeds='[900001,900002]' --output_dir=outputs/eval/online
    uncgrasp-eval --policy.path=oracle --output_dir=outputs/eval/oracle     # the scripted oracle
    uncgrasp-eval --policy.path=random --output_dir=outputs/eval/random     # a random valid grasp
    uncgrasp-eval --policy.path=labels --output_dir=outputs/eval/labels     # the heuristic labels' best grasp
    uncgrasp-eval --run_dir=outputs/online_mv --output_dir=...              # every checkpoint: curves

Every method faces the same arrangements (a scene is its seed); an episode is `env.max_attempts`
(25) grasps or a clear bin; policies act greedily. `--repeats=R` runs each scene R times, each under
its own draw of camera noise: a greedy policy's score on a bin moves with that noise, so one repeat is
one sample of it. Writes metrics.json (grasp_success_rate, clearing_rate, mean/std/95 % CI over
scenes x repeats, the counts, `per_class` success and removal
per object class, the oracle's `calibration`), episodes.csv, PNG plots (per_class.png) and, for
learned policies, the reward and normalised uncertainty maps of the first `map_scenes` scenes, and
`diagnostics` (per grasp in diagnostics.csv: the scheduled UCB bonus against the Q gap, whether UCB
would change the greedy choice, the agents' spread at the chosen pixel, refusals).
"""


import json
import logging
import re
from concurrent.futures import Executor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import torch
from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from tqdm import tqdm

from lerobot_uncgrasp.cli import policy_config_from_path
from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
from lerobot_uncgrasp.eval.metrics import (
    REFUSED,
    EpisodeResult,
    aggregate,
    failure_verdict,
    write_episodes_csv,
    write_rows_csv,
)
from lerobot_uncgrasp.eval.plots import plot_curves, plot_episode_outcomes, plot_map_figure, plot_per_class
from lerobot_uncgrasp.registry import register_all
from lerobot_uncgrasp.reproducibility import software_environment

register_all()

logger = logging.getLogger(__name__)

REFERENCE_POLICIES = ("oracle", "random", "labels")
DEFAULT_SCENE_SEEDS = [900_001, 900_002]  # training scenes start at 10_000 (OnlineConfig.scene_seed)


def default_eval_env() -> UncGraspBinEnvConfig:
    """The paper's evaluation scenes: 17 hard objects, 25 attempts."""
    return UncGraspBinEnvConfig(task="hard", num_objects=17, max_attempts=25)


@dataclass
class UncGraspEvalConfig:
    env: UncGraspBinEnvConfig = field(default_factory=default_eval_env)
    policy: PreTrainedConfig | None = None
    # Set from --policy.path: "oracle", "random" or a checkpoint folder (pretrained_model).
    policy_path: str | None = None
    scene_seeds: list[int] = field(default_factory=lambda: list(DEFAULT_SCENE_SEEDS))
    repeats: int = 1  # each scene again under another draw of camera noise (repeat r: sensor seed r)
    # Learning curves: an uncgrasp-online output folder (all its checkpoints) and/or checkpoint folders.
    run_dir: str | None = None
    checkpoints: list[str] = field(default_factory=list)
    map_scenes: int = 1  # map figures for the first this-many scene seeds
    output_dir: Path | None = None
    seed: int = 0
    device: str = "cpu"
    progress: bool = True

    def __post_init__(self):
        path = parser.get_path_arg("policy")
        if path:
            self.policy_path = path
        if self.policy_path and self.policy_path not in REFERENCE_POLICIES:
            self.policy = policy_config_from_path(self.policy_path)
        if self.env is None:
            self.env = default_eval_env()
        if self.output_dir is not None:
            self.output_dir = Path(self.output_dir)

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]

    def validate(self) -> None:
        if not (self.policy_path or self.run_dir or self.checkpoints):
            raise ValueError("Give --policy.path=<checkpoint>|oracle|random, or --run_dir / --checkpoints for curves")
        if not self.scene_seeds:
            raise ValueError("scene_seeds is empty")
        if self.repeats < 1:
            raise ValueError(f"repeats must be at least 1, got {self.repeats}")
        if self.output_dir is None:
            raise ValueError("Give --output_dir")
        if self.policy is not None and (self.policy.map_height, self.policy.map_width) != (self.env.map_height, self.env.map_width):
            raise ValueError(
                f"The env serves {self.env.map_height}x{self.env.map_width} maps, the policy reads "
                f"{self.policy.map_height}x{self.policy.map_width}: give --env.map_height={self.policy.map_height} "
                f"--env.map_width={self.policy.map_width}"
            )


# -- the graspers: what turns the current maps into a grasp ------------------------------------------


class PolicyGrasper:
    """A learned uncgrasp checkpoint, acting greedily."""

    def __init__(self, path: str | Path, device: str = "cpu"):
        from lerobot_uncgrasp.hub.transfer import resolve_pretrained
        from lerobot_uncgrasp.online.policies import make_processors
        from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

        self.path = resolve_pretrained(path)  # a Hub repo id: its download, or the shipped copy when offline
        self.policy = UncGraspPolicy.from_pretrained(str(self.path)).to(device).eval()
        self.preprocessor, self.postprocessor = make_processors(self.policy.config, self.path)
        self.map_shape = (self.policy.config.map_height, self.policy.config.map_width)
        self.diagnostics: list[dict[str, float]] = []  # one row per grasp sent (`selection_diagnostics`)

    def observation(self, env) -> dict[str, torch.Tensor]:
        """The env's last maps as the policy reads them: a preprocessed batch of one."""
        return self.preprocessor(env.unwrapped.last_maps.to_policy_batch())

    def act(self, env) -> np.ndarray | None:
        from lerobot_uncgrasp.policy.uncertainty import diagnostics_row

        batch = self.observation(env)
        with torch.no_grad():
            action = self.policy.select_action(batch, explore=False)
        if bool(self.policy.last_selection["no_grasp"][0]):
            return None
        self.diagnostics.append(diagnostics_row(self.policy.last_selection.get("diagnostics")))
        return np.asarray(self.postprocessor(action), dtype=np.float32).reshape(-1)[:5]

    def outcome(self, scene_seed: int, info: dict) -> None:
        """The env's answer to the last grasp, beside that grasp's diagnostics."""
        if self.diagnostics:
            self.diagnostics[-1].update(scene_seed=int(scene_seed), refused=float(bool(info.get("refused", False))),
                                        success=float(bool(info.get("grasp_success", False))))

    def new_episode(self) -> None:
        self.policy.reset()

    def refused(self) -> None:
        """The cell refused the last grasp: it moved nothing, so never ask for that pixel again this episode."""
        self.policy.exclude_pixel(self.policy.last_selection["pixel"][0])

    def maps(self, env) -> tuple[dict[str, np.ndarray], tuple[int, int] | None]:
        batch = self.observation(env)
        with torch.no_grad():
            maps = self.policy.predict_maps(batch)
            self.policy.select_action(batch, explore=False)
        pixel = self.policy.last_selection["pixel"][0].tolist()
        self.policy.reset()  # a look at the first view, not a grasp: the retry memory must not count it
        keys = ("q", "v_epistemic", "v_aleatoric", "v_total")
        return {k: maps[k][0].cpu().numpy() for k in keys if k in maps}, (None if pixel[0] < 0 else tuple(pixel))


class OracleGrasper:
    """The twin's scripted oracle (a dense search scored by the twin's own seal and hold physics):
    the upper reference. `last_prediction` is (predicted load, predicted hold) of its last grasp."""

    map_shape = None
    # When nothing is predicted to seal, the oracle presses a screened point: that can shift the
    # pile so that something seals. After this many such presses in a row nothing has moved into
    # reach, and the oracle stops (no grasp): the object is beyond the twin's limit in that pose.
    max_blind_presses = 2

    def __init__(self):
        self.last_prediction: tuple[float, bool] | None = None
        self.blind_presses = 0

    def new_episode(self) -> None:
        self.blind_presses = 0

    def act(self, env) -> np.ndarray | None:
        from lerobot_uncgrasp.sim import oracle_action

        a, chosen, _ = oracle_action(env.unwrapped.scene, return_all=True)
        self.last_prediction = None if chosen is None else (float(chosen.load), bool(chosen.predicted_hold))
        self.blind_presses = self.blind_presses + 1 if chosen is not None and not chosen.seal.sealed else 0
        if self.blind_presses > self.max_blind_presses:
            return None
        return None if not np.all(np.isfinite(a)) else np.asarray(a, dtype=np.float32)


class LabelsGrasper:
    """The heuristic labels as a policy (the pretraining targets' best grasp, `best_label_grasp`):
    the reference every learned policy starts from, on the same maps, grid and scenes. No
    object by the labels (Q = 0 everywhere) is a no-grasp, as for a learned policy."""

    map_shape = None

    def __init__(self, config=None):
        from lerobot_uncgrasp.datasets.labels import LabelConfig

        self.config = config or LabelConfig()

    def labels(self, env):
        """The heuristic labels (`GraspLabels`) of the env's current maps, against its empty bin."""
        from lerobot_uncgrasp.datasets.labels import heuristic_labels
        from lerobot_uncgrasp.datasets.make_dataset import empty_bin_background

        scene = env.unwrapped.scene
        return heuristic_labels(env.unwrapped.last_maps, scene.grid.cell_size, empty_bin_background(scene), self.config)

    def act(self, env) -> np.ndarray | None:
        from lerobot_uncgrasp.datasets.labels import best_label_grasp

        labels = self.labels(env)
        if labels.q.max() <= 0:
            return None
        action, _ = best_label_grasp(labels, env.unwrapped.last_maps, env.unwrapped.scene.grid)
        return action


class RandomGrasper:
    """A uniformly random pixel with valid depth, approached straight down: the lower reference."""

    map_shape = None

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def act(self, env) -> np.ndarray | None:
        maps = env.unwrapped.last_maps
        valid = np.flatnonzero(maps.mask)
        if valid.size == 0:
            return None
        r, c = np.divmod(int(self.rng.choice(valid)), maps.mask.shape[1])
        grid = env.unwrapped.scene.grid
        x, y = grid.pixel_to_xy(r, c)
        return np.array([x, y, grid.floor_z + maps.height[r, c], 0.0, 0.0], dtype=np.float32)


def make_grasper(path: str, device: str = "cpu", seed: int = 0):
    if path == "oracle":
        return OracleGrasper()
    if path == "random":
        return RandomGrasper(seed)
    if path == "labels":
        return LabelsGrasper()
    return PolicyGrasper(path, device)


# -- the protocol ------------------------------------------------------------------------------------


def _env_for(env_cfg: EnvConfig, map_shape: tuple[int, int] | None):
    from lerobot_uncgrasp.online.actor import make_grasp_env

    if map_shape is not None and (env_cfg.map_height, env_cfg.map_width) != tuple(map_shape):
        raise ValueError(
            f"The env serves {env_cfg.map_height}x{env_cfg.map_width} maps, the policy was trained on "
            f"{map_shape[0]}x{map_shape[1]}: give --env.map_height={map_shape[0]} --env.map_width={map_shape[1]}"
        )
    return make_grasp_env(env_cfg)


def run_episodes(grasper, env_cfg: EnvConfig, scene_seeds: list[int], repeats: int = 1, map_dir: Path | None = None,
                 map_scenes: int = 0, label: str = "", progress: bool = True, first_repeat: int = 0) -> list[EpisodeResult]:
    """Each (scene seed, repeat) once: reset to the scene, grasp until clear or out of attempts.

    A repeat is the same bin under another draw of camera noise (repeat r > 0: `sensor_seed` r; repeat 0 the
    scene's own stream, what every single evaluation sees), so a greedy policy's repeats are distinct episodes.
    `first_repeat` numbers them from there (one repeat of a split evaluation)."""
    env = _env_for(env_cfg, grasper.map_shape)
    results = []
    jobs = [(s, r) for s in scene_seeds for r in range(first_repeat, first_repeat + repeats)]
    try:
        for n, (seed, repeat) in enumerate(tqdm(jobs, desc=f"eval {label}".strip(), disable=not progress, leave=False)):
            _, info = env.reset(seed=int(seed), options={"sensor_seed": repeat} if repeat else None)
            if hasattr(grasper, "new_episode"):
                grasper.new_episode()
            ep = EpisodeResult(scene_seed=int(seed), repeat=repeat, objects_total=int(info["objects_total"]),
                               objects_remaining=int(info["objects_remaining"]),
                               objects_total_by_class=dict(info.get("objects_total_by_class", {})))
            if "objects_picked" in info:
                ep.objects_picked = int(info["objects_picked"])
            if map_dir is not None and repeat == first_repeat and n // repeats < map_scenes and hasattr(grasper, "maps"):
                maps, pixel = grasper.maps(env)
                m = env.unwrapped.last_maps
                map_dir.mkdir(parents=True, exist_ok=True)
                stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", label or "policy")
                plot_map_figure(map_dir / f"{stem}_scene{seed}.png", m.color, maps, m.mask, pixel,
                                title=f"{label} scene {seed}".strip())
            terminated = truncated = False
            while not (terminated or truncated):
                try:
                    action = grasper.act(env)
                except Exception:
                    logger.exception("Grasper raised on scene %d; the episode ends", seed)
                    ep.errors += 1
                    break
                if action is None:
                    ep.no_grasp = True
                    break
                _, reward, terminated, truncated, info = env.step(action)
                ep.attempts += 1
                success = bool(info.get("grasp_success", reward > 0))
                ep.successes += int(success)
                ep.refused += int(bool(info.get("refused", False)))
                if info.get("refused") and hasattr(grasper, "refused"):
                    grasper.refused()
                if hasattr(grasper, "outcome"):
                    grasper.outcome(seed, info)
                ep.objects_remaining = int(info["objects_remaining"])
                ep.outcomes.append(int(success))
                ep.attempt_classes.append(str(info.get("object_class", "")))
                if info.get("refused"):
                    ep.attempt_verdicts.append(REFUSED)
                else:
                    known = success or "failure_reason" in info
                    ep.attempt_verdicts.append(failure_verdict(success, info.get("failure_reason")) if known else "")
                if "objects_picked" in info:
                    ep.objects_picked = int(info["objects_picked"])
                    ep.objects_picked_by_class = dict(info.get("objects_picked_by_class", {}))
                prediction = getattr(grasper, "last_prediction", None)
                if prediction is not None:
                    ep.predicted_load.append(prediction[0])
                    ep.predicted_hold.append(prediction[1])
            results.append(ep)
    finally:
        env.close()
    return results


def evaluate(policy_path: str, env_cfg: EnvConfig, scene_seeds: list[int], output_dir: Path, repeats: int = 1,
             map_scenes: int = 1, label: str | None = None, device: str = "cpu", seed: int = 0, progress: bool = True) -> dict:
    """Evaluate one method; writes metrics.json, episodes.csv, episodes.png (and maps/) under output_dir."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    label = label or _label(policy_path)
    grasper = make_grasper(policy_path, device, seed)
    episodes = run_episodes(grasper, env_cfg, scene_seeds, repeats, output_dir / "maps", map_scenes, label, progress)
    metrics = {
        "method": label,
        "policy_path": str(policy_path),
        "task": env_cfg.task,
        "num_objects": getattr(env_cfg, "num_objects", None),
        "max_attempts": getattr(env_cfg, "max_attempts", None),
        "scene_seeds": [int(s) for s in scene_seeds],
        "repeats": repeats,
        "environment": software_environment(),
        **aggregate(episodes),
    }
    if hasattr(grasper, "diagnostics"):  # a learned policy: the UCB bonus against the Q gap, the agents' spread
        from lerobot_uncgrasp.policy.uncertainty import summarize_diagnostics

        rows = [{k: v for k, v in r.items() if k not in ("scene_seed", "success")} for r in grasper.diagnostics]
        metrics["diagnostics"] = summarize_diagnostics(rows)
        write_rows_csv(output_dir / "diagnostics.csv", grasper.diagnostics)
    (output_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    write_episodes_csv(output_dir / "episodes.csv", episodes, {"method": label})
    plot_episode_outcomes(output_dir / "episodes.png", [e.outcomes for e in episodes], title=label)
    if metrics.get("per_class"):
        plot_per_class(output_dir / "per_class.png", {label: metrics["per_class"]})
    return metrics


def _label(path: str) -> str:
    if path in REFERENCE_POLICIES:
        return path
    step = checkpoint_step(path)
    return f"step {step}" if step is not None else Path(path).parent.name or str(path)


def checkpoint_step(path: str | Path) -> int | None:
    """The learner step of `.../checkpoints/<step>/pretrained_model`, else None."""
    m = re.search(r"checkpoints/(\d+)/pretrained_model/?$", str(Path(path).resolve()))
    return int(m.group(1)) if m else None


def curve_step_dir(output_dir: Path, step: int) -> Path:
    """Where `evaluate_curve` writes the evaluation of the checkpoint at `step` (metrics.json, maps/)."""
    return Path(output_dir) / f"step_{step:06d}"


def curve_row(step: int, metrics: dict) -> dict:
    """One learning-curve row: the checkpoint's step and its scalar metrics (diagnostics prefixed diag_)."""
    return {"step": step, **{k: v for k, v in metrics.items() if k not in ("per_episode", "per_class", "calibration", "diagnostics")},
            **{f"diag_{k}": v for k, v in metrics.get("diagnostics", {}).items()}}


def evaluate_curve(paths: list[tuple[int, str]], env_cfg: EnvConfig, scene_seeds: list[int], output_dir: Path,
                   repeats: int = 1, map_scenes: int = 1, device: str = "cpu", method: str = "policy", progress: bool = True,
                   executor: Executor | None = None) -> list[dict]:
    """Evaluate (step, checkpoint) pairs: a learning curve; writes curve.csv and curve.png. With an
    `executor` (e.g. `eval.pipeline.evaluation_pool`) the checkpoints are evaluated side by side."""
    jobs = [partial(evaluate, path, env_cfg, scene_seeds, curve_step_dir(output_dir, step), repeats, map_scenes,
                    label=f"{method} step {step}", device=device, progress=progress) for step, path in paths]
    if executor is None:
        metrics = [job() for job in jobs]
    else:
        metrics = [future.result() for future in [executor.submit(job) for job in jobs]]
    rows = [curve_row(step, m) for (step, _), m in zip(paths, metrics, strict=True)]
    write_rows_csv(Path(output_dir) / "curve.csv", rows)
    plot_curves(Path(output_dir) / "curve.png", {method: rows})
    return rows


def run_eval(cfg: UncGraspEvalConfig) -> dict:
    cfg.validate()
    out = Path(cfg.output_dir)
    curve_paths: list[tuple[int, str]] = []
    if cfg.run_dir:
        from lerobot_uncgrasp.online.checkpoint import list_checkpoints

        curve_paths += [(s, str(p)) for s, p in list_checkpoints(Path(cfg.run_dir))]
        if not curve_paths:
            raise FileNotFoundError(f"No checkpoints under {cfg.run_dir}/checkpoints")
    for i, p in enumerate(cfg.checkpoints):
        step = checkpoint_step(p)
        curve_paths.append((step if step is not None else i, p))
    if curve_paths:
        rows = evaluate_curve(sorted(curve_paths), cfg.env, cfg.scene_seeds, out, cfg.repeats, cfg.map_scenes, cfg.device,
                              progress=cfg.progress)
        final = dict(rows[-1])
        final["curve"] = rows
        if cfg.policy_path:
            final["reference"] = evaluate(cfg.policy_path, cfg.env, cfg.scene_seeds, out / "reference", cfg.repeats,
                                          cfg.map_scenes, device=cfg.device, progress=cfg.progress)
        (out / "metrics.json").write_text(json.dumps(final, indent=2))
        return final
    return evaluate(cfg.policy_path, cfg.env, cfg.scene_seeds, out, cfg.repeats, cfg.map_scenes, device=cfg.device,
                    seed=cfg.seed, progress=cfg.progress)
