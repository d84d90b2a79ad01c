"""The steps an experiment chains, each skipped when its result is already on disk (so a killed
experiment resumes): pretraining data -> offline training (LeRobot's own `lerobot-train`) ->
online runs (`run_online`) -> evaluation (`evaluate`, `evaluate_curve`) -> tables and plots.

`uncgrasp-ablate` and the demo are built from these.
"""

import json
import logging
import multiprocessing
import os
import shutil
import subprocess
import sys
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path

from lerobot_uncgrasp.eval.plots import plot_bars, plot_curves

logger = logging.getLogger(__name__)

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIGS = REPO_ROOT / "configs"


def _bin(name: str) -> str:
    """A console script of this venv (next to the running python), else the PATH one."""
    local = Path(sys.executable).parent / name
    return str(local) if local.exists() else name


def _run(cmd: list[str], log_path: Path) -> None:
    log_path.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, HF_HUB_OFFLINE="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    logger.info("$ %s  (log: %s)", " ".join(cmd), log_path)
    with open(log_path, "w") as log:
        proc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
    if proc.returncode != 0:
        tail = log_path.read_text()[-3000:]
        raise RuntimeError(f"{' '.join(cmd[:3])} failed with exit code {proc.returncode}; the end of {log_path}:\n{tail}")


def ensure_dataset(root: Path, repo_id: str, num_scenes: int, map_shape: tuple[int, int] | None,
                   camera_shape: tuple[int, int] | None = None, seed: int = 0, log_dir: Path | None = None,
                   config: str = "make_dataset.json", extra: list[str] | None = None) -> Path:
    """The pretraining dataset (regular objects, unless `extra` flags of `uncgrasp-make-dataset` say
    otherwise) at `root`, made with `uncgrasp-make-dataset` if absent or short (the tool resumes a partial one)."""
    info = Path(root) / "meta" / "info.json"
    if info.exists() and json.loads(info.read_text()).get("total_episodes", 0) >= num_scenes:
        return Path(root)
    # The command's module, not its console script: the same code whatever entry points are installed.
    cmd = [sys.executable, "-m", "lerobot_uncgrasp.scripts.uncgrasp_make_dataset", f"--config_path={CONFIGS / config}", f"--root={root}",
           f"--repo_id={repo_id}", f"--num_scenes={num_scenes}", f"--seed={seed}"]
    if map_shape is not None:
        cmd += [f"--map_height={map_shape[0]}", f"--map_width={map_shape[1]}"]
    if camera_shape is not None:
        cmd += [f"--camera_height={camera_shape[0]}", f"--camera_width={camera_shape[1]}"]
    cmd += list(extra or [])
    _run(cmd, Path(log_dir or Path(root).parent) / f"make_dataset_{Path(root).name}.log")
    return Path(root)


def train_offline(output_dir: Path, dataset_root: Path, dataset_repo_id: str, critic: str, steps: int,
                  save_freq: int | None = None, extra: list[str] | None = None, seed: int = 1000) -> Path:
    """Offline pretraining with `lerobot-train` and the offline config of `critic`; returns the
    `pretrained_model` folder of its last checkpoint."""
    last = Path(output_dir) / "checkpoints" / "last" / "pretrained_model"
    done = Path(output_dir) / "checkpoints" / "last" / "training_state" / "training_step.json"
    if done.exists() and json.loads(done.read_text())["step"] >= steps:
        return last
    if Path(output_dir).exists():  # a killed run: lerobot-train refuses an existing folder without resume
        shutil.rmtree(output_dir)
    cmd = [_bin("lerobot-train"), f"--config_path={CONFIGS / f'offline_{critic}.json'}",
           f"--dataset.root={dataset_root}", f"--dataset.repo_id={dataset_repo_id}", f"--output_dir={output_dir}",
           f"--steps={steps}", f"--save_freq={save_freq or steps}", f"--log_freq={max(1, min(100, steps // 10))}",
           "--num_workers=0", "--policy.device=cpu", "--policy.push_to_hub=false", f"--seed={seed}",
           f"--job_name=offline_{critic}", *(extra or [])]
    _run(cmd, Path(output_dir).parent / f"{Path(output_dir).name}.log")
    return last


def learning_rate_overrides(lr: float | None) -> list[str]:
    """The policy flags that set the learners' actor and critic lr (none for None: the checkpoint's own)."""
    return [f"--actor_lr={lr}", f"--critic_lr={lr}"] if lr is not None else []


def run_online_strategy(output_dir: Path, policy_path: Path, env_cfg, exploration: str, uncertainty: str = "epistemic",
                        schedule: str = "cosine", online_steps: int = 3000, checkpoint_every: int = 500, seed: int = 0,
                        progress: bool = True, policy_overrides: list[str] | None = None, **overrides) -> dict:
    """One `uncgrasp-online` run from an offline checkpoint (resumes / skips when already done), exploring
    as `exploration` / `uncertainty` / `schedule` say; a cosine delta decays over the run's `online_steps`.

    The method goes into the policy config the way `--policy.exploration=...` typed after
    `--policy.path` would (its own fields, applied over the checkpoint's config), and so do
    `policy_overrides` (["--critic_lr=0.0001", ...]); `overrides` are OnlineConfig fields."""
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.online.run import run_online

    method = [f"--exploration={exploration}", f"--uncertainty={uncertainty}", f"--ucb_schedule={schedule}",
              f"--ucb_schedule_steps={online_steps}"]
    policy_cfg = PreTrainedConfig.from_pretrained(str(policy_path), cli_overrides=[*method, *(policy_overrides or [])])
    policy_cfg.pretrained_path = Path(policy_path)
    cfg = OnlineConfig(policy=policy_cfg, env=env_cfg, output_dir=Path(output_dir), online_steps=online_steps,
                       checkpoint_every=checkpoint_every, seed=seed, progress=progress, **overrides)
    return run_online(cfg)


def method_name(exploration: str, uncertainty: str = "epistemic", schedule: str = "fixed") -> str:
    if exploration != "ucb":
        return exploration
    return f"{uncertainty}" + (" adaptive" if schedule == "cosine" else "")


def evaluated_with(metrics: dict, env_cfg, scene_seeds: list[int], repeats: int) -> bool:
    """Whether a stored evaluation used this protocol (scenes, repeats, objects, attempts): a rerun
    with other settings must evaluate again, not report the old scenes."""
    return (metrics.get("scene_seeds") == [int(s) for s in scene_seeds] and metrics.get("repeats") == repeats
            and metrics.get("num_objects") == env_cfg.num_objects and metrics.get("max_attempts") == env_cfg.max_attempts)


def _one_torch_thread() -> None:
    import torch

    torch.set_num_threads(1)


def evaluation_pool(workers: int) -> ProcessPoolExecutor:
    """`workers` processes for evaluations side by side (`executor.submit(cached_evaluate, ...)`), one
    torch thread each: an evaluation is mostly simulation, one core's work, so two of them on two cores
    take the time of one. Spawned, not forked: the parent may hold Ray or torch threads."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_one_torch_thread)


def cached_evaluate(out: Path, policy_path: str, env_cfg, scene_seeds: list[int], repeats: int = 1, label: str | None = None) -> dict:
    """`evaluate` into `out`, or its stored metrics.json if that used the same protocol."""
    from lerobot_uncgrasp.eval.run import evaluate

    if (Path(out) / "metrics.json").exists():
        metrics = json.loads((Path(out) / "metrics.json").read_text())
        if evaluated_with(metrics, env_cfg, scene_seeds, repeats):
            return metrics
    return evaluate(str(policy_path), env_cfg, scene_seeds, out, repeats, map_scenes=1, label=label)


def cached_curve(out: Path, run_dir: Path, env_cfg, scene_seeds: list[int], repeats: int = 1, method: str = "policy",
                 executor: Executor | None = None) -> list[dict]:
    """`evaluate_curve` over every checkpoint of an online run (rows.json in `out`), reusing the
    stored rows if they cover the same checkpoints under the same protocol; side by side in `executor`."""
    from lerobot_uncgrasp.eval.run import evaluate_curve
    from lerobot_uncgrasp.online.checkpoint import list_checkpoints

    rows_path = Path(out) / "rows.json"
    rows = json.loads(rows_path.read_text()) if rows_path.exists() else []
    checkpoints = list_checkpoints(run_dir)
    if rows and [r["step"] for r in rows] == [s for s, _ in checkpoints] and all(
            evaluated_with(r, env_cfg, scene_seeds, repeats) for r in rows):
        return rows
    rows = evaluate_curve([(s, str(p)) for s, p in checkpoints], env_cfg, scene_seeds, out, repeats, map_scenes=1, method=method,
                          executor=executor)
    rows_path.write_text(json.dumps(rows, indent=2))
    return rows


def markdown_table(rows: list[dict], columns: list[tuple[str, str]]) -> str:
    """rows of dicts -> a Markdown table; columns = [(key, header)]; floats as percentages where in [0, 1]."""
    def fmt(key, v):
        if isinstance(v, float):
            if key.endswith(("_std", "_ci95", "rate")):
                return f"{100 * v:.1f}"
            return f"{v:.3g}"
        return str(v)

    out = ["| " + " | ".join(h for _, h in columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        out.append("| " + " | ".join(fmt(k, r.get(k, "")) for k, _ in columns) + " |")
    return "\n".join(out)


RESULT_COLUMNS = [
    ("method", "method"),
    ("grasp_success_rate", "grasp success %"),
    ("grasp_success_rate_ci95", "± 95 % CI"),
    ("clearing_rate", "clearing %"),
    ("clearing_rate_ci95", "± 95 % CI"),
    ("attempts", "attempts"),
    ("successes", "successes"),
    ("objects_removed", "removed"),
    ("objects_total", "objects"),
]


def write_comparison(out_dir: Path, finals: dict[str, dict], curves: dict[str, list[dict]], title: str,
                     references: dict[str, dict] | None = None) -> str:
    """results.json, final.png, curves.png and the Markdown table of one comparison; returns the table.
    The plots' error bars and bands are the table's: 95 % confidence intervals."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "results.json").write_text(json.dumps({"final": finals, "curves": curves}, indent=2, default=str))
    plot_bars(out_dir / "final.png", finals, title=f"{title} (95 % CI)", error="ci95")
    if curves:
        plot_curves(out_dir / "curves.png", curves, title=f"{title} (95 % CI)", references=references, band="ci95")
    rows = [{"method": m, **{k: v for k, v in r.items() if k != "method"}} for m, r in finals.items()]
    return markdown_table(rows, RESULT_COLUMNS)
