"""The paper's experiments, one command each (`uncgrasp-ablate`: `scripts/uncgrasp_ablate.py`).

    uncgrasp-ablate --experiment=uncertainty            # MV and QR: offline, sac, UCB epistemic /
                                                        # aleatoric / total, epistemic adaptive
    uncgrasp-ablate --experiment=data                   # epistemic adaptive, a checkpoint every 500 steps
    uncgrasp-ablate --experiment=quantiles              # QR with K = 10, 20, 100
    uncgrasp-ablate --experiment=uncertainty --quick    # the same at a scale that finishes in minutes

Defaults are the paper's scale (300 pretraining scenes, 4000 offline + 3000 online steps, N = 3,
2 evaluation scenes of 17 hard objects, 25 attempts). Every step is skipped when its result is on
disk, so a rerun resumes. Each experiment writes `<work_dir>/<experiment>/`: report.md (the
Markdown tables, the seeds and the commands), results.json, final.png and curves.png per group.
"""

import logging
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
from lerobot_uncgrasp.eval.pipeline import (
    cached_curve,
    cached_evaluate,
    ensure_dataset,
    learning_rate_overrides,
    method_name,
    run_online_strategy,
    train_offline,
    write_comparison,
)
from lerobot_uncgrasp.eval.run import DEFAULT_SCENE_SEEDS, curve_row

logger = logging.getLogger(__name__)

EXPERIMENTS = ("uncertainty", "data", "quantiles")
# (exploration, uncertainty, schedule) of experiment 1, after the offline baseline, in the order they
# run: the paper's method first (experiment 2 reuses its run), so a cut-short run has it.
UNCERTAINTY_METHODS = [
    ("ucb", "epistemic", "cosine"),
    ("sac", "epistemic", "fixed"),
    ("ucb", "epistemic", "fixed"),
    ("ucb", "aleatoric", "fixed"),
    ("ucb", "total", "fixed"),
]
# The tables in the paper's order: the baselines, the uncertainty types, the adaptive delta.
TABLE_ORDER = ["offline", "sac", "epistemic", "aleatoric", "total", "epistemic adaptive"]

# The scale of the fields left unset (None): the paper's, or with --quick one that finishes in
# minutes. A value the user gives is kept either way.
SCALES = {
    "paper": {"work_dir": Path("results/ablate"), "num_scenes": 300, "map_height": None, "map_width": None,
              "camera_height": None, "camera_width": None, "offline_steps": 4000, "online_steps": 3000,
              "checkpoint_every": 500, "quantiles": [10, 20, 100], "eval_scene_seeds": list(DEFAULT_SCENE_SEEDS),
              "eval_max_attempts": 25},
    "quick": {"work_dir": Path("results/ablate_quick"), "num_scenes": 20, "map_height": 48, "map_width": 64,
              "camera_height": 240, "camera_width": 320, "offline_steps": 60, "online_steps": 48,
              "checkpoint_every": 24, "quantiles": [10, 20], "eval_scene_seeds": [900_001], "eval_max_attempts": 10},
}


@dataclass
class AblateConfig:
    experiment: str = "uncertainty"
    quick: bool = False  # the quick scale for every field below that is left unset (see SCALES)
    # Shared by the experiments: data, offline and online runs are reused. None: results/ablate[_quick].
    work_dir: Path | None = None
    # Pretraining data (regular objects).
    dataset_repo_id: str = "local/uncgrasp_pretrain_regular"
    num_scenes: int | None = None
    map_height: int | None = None  # None: the cell's 96 x 128 (48 x 64 with --quick)
    map_width: int | None = None
    camera_height: int | None = None  # None: the D415's 480 x 640 (240 x 320 with --quick)
    camera_width: int | None = None
    # Offline and online training.
    offline_steps: int | None = None
    online_steps: int | None = None
    checkpoint_every: int | None = None
    train_ratio: float = 6.0
    # Share of learner steps on batches of the pretraining data (dense targets) instead of grasps.
    # Not in the paper. On the twin (MV, 2 hard evaluation scenes) 600 online steps on grasps alone
    # took the offline policy from 0.24 to 0.14 grasp success; with half the steps offline (measured
    # with the actor still trained at every pixel) 0.28; epistemic UCB with it: 0.30 after 1500 steps (10 scenes).
    # (No percent sign in these lines: draccus makes them the --help text, which argparse formats with it.)
    offline_fraction: float = 0.5
    # The learners' actor and critic lr online: the paper's 1e-4. On the twin's hard bins (3 seeds x 2 evaluations,
    # 60 held-out scenes) it ends 3000 steps 2.3 points of success above the offline recipe's 1e-3, and its curve
    # does not fall after 500 steps where 1e-3's does (docs/results/online_lr). None: the offline checkpoint's.
    online_lr: float | None = 1e-4
    num_actors: int = 1
    critics: list[str] = field(default_factory=lambda: ["mv", "qr"])
    quantiles: list[int] | None = None
    online_task: str = "hard"
    online_min_objects: int = 10
    online_max_objects: int = 17
    # Evaluation.
    eval_scene_seeds: list[int] | None = None
    eval_repeats: int = 1
    eval_num_objects: int = 17
    eval_max_attempts: int | None = None
    seed: int = 0
    num_cpus: int = 2

    def __post_init__(self):
        if self.experiment not in EXPERIMENTS:
            raise ValueError(f"experiment must be one of {EXPERIMENTS}, got {self.experiment!r}")
        if (self.map_height is None) != (self.map_width is None):
            raise ValueError("Give both --map_height and --map_width, or neither")
        for name, value in SCALES["quick" if self.quick else "paper"].items():
            if getattr(self, name) is None:
                setattr(self, name, value)
        self.work_dir = Path(self.work_dir)

    @property
    def online_policy_overrides(self) -> list[str]:
        """The policy flags an online run adds to its offline checkpoint's config."""
        return learning_rate_overrides(self.online_lr)

    @property
    def map_size(self) -> dict:
        """The env flags of the map size (none: the env's default, the cell's grid)."""
        return {"map_height": self.map_height, "map_width": self.map_width} if self.map_height else {}


class Experiment:
    """Paths and the shared steps (dataset, offline checkpoints, online runs, evaluations)."""

    def __init__(self, cfg: AblateConfig):
        self.cfg = cfg
        self.root = cfg.work_dir
        self.out = cfg.work_dir / cfg.experiment
        self.out.mkdir(parents=True, exist_ok=True)
        maps = (cfg.map_height, cfg.map_width) if cfg.map_height else None
        camera = (cfg.camera_height, cfg.camera_width) if cfg.camera_height else None
        self.dataset = ensure_dataset(self.root / "datasets" / "pretrain_regular", cfg.dataset_repo_id, cfg.num_scenes,
                                      maps, camera, seed=cfg.seed, log_dir=self.root / "logs")
        cam = {"camera_height": cfg.camera_height, "camera_width": cfg.camera_width} if camera else {}
        cam.update(cfg.map_size)
        self.online_env = UncGraspBinEnvConfig(task=cfg.online_task, num_objects=cfg.online_min_objects,
                                               max_num_objects=cfg.online_max_objects, **cam)
        self.eval_env = UncGraspBinEnvConfig(task=cfg.online_task, num_objects=cfg.eval_num_objects,
                                             max_attempts=cfg.eval_max_attempts, **cam)

    def offline(self, critic: str, quantiles: int | None = None) -> Path:
        name = f"{critic}" + (f"_k{quantiles}" if quantiles else "")
        extra = [f"--policy.num_quantiles={quantiles}"] if quantiles else []
        return train_offline(self.root / "offline" / name, self.dataset, self.cfg.dataset_repo_id, critic,
                             self.cfg.offline_steps, extra=extra)

    def online(self, name: str, offline_path: Path, exploration: str, uncertainty: str, schedule: str) -> Path:
        run_dir = self.root / "online" / name
        run_online_strategy(run_dir, offline_path, self.online_env, exploration, uncertainty, schedule,
                            online_steps=self.cfg.online_steps, checkpoint_every=self.cfg.checkpoint_every,
                            seed=self.cfg.seed, train_ratio=self.cfg.train_ratio, num_actors=self.cfg.num_actors,
                            num_cpus=self.cfg.num_cpus, offline_fraction=self.cfg.offline_fraction,
                            offline_dataset_root=str(self.dataset) if self.cfg.offline_fraction > 0 else None,
                            offline_dataset_repo_id=self.cfg.dataset_repo_id,
                            policy_overrides=self.cfg.online_policy_overrides)
        return run_dir

    def evaluate(self, name: str, path: Path | str) -> dict:
        return cached_evaluate(self.root / "eval" / name, str(path), self.eval_env, self.cfg.eval_scene_seeds,
                               self.cfg.eval_repeats, label=name)

    def curve(self, name: str, run_dir: Path, offline_metrics: dict) -> list[dict]:
        rows = cached_curve(self.root / "eval" / f"{name}_curve", run_dir, self.eval_env, self.cfg.eval_scene_seeds,
                            self.cfg.eval_repeats, method=name)
        return [curve_row(0, offline_metrics), *rows]

    def report(self, title: str, sections: list[tuple[str, str]]) -> Path:
        c = self.cfg
        lines = [f"# {title}", "", f"Scale: {c.num_scenes} pretraining scenes, {c.offline_steps} offline steps, "
                 f"{c.online_steps} online steps per learner at {c.train_ratio:g} steps per grasp, N = 3 learners, "
                 f"checkpoints every {c.checkpoint_every} steps{' (--quick)' if c.quick else ''}; "
                 f"{100 * c.offline_fraction:g} % of the online learner steps on pretraining batches.",
                 f"Online bins: {c.online_task}, {c.online_min_objects}-{c.online_max_objects} objects. Evaluation: "
                 f"{len(c.eval_scene_seeds)} scene(s) of {c.eval_num_objects} {c.online_task} objects, "
                 f"{c.eval_max_attempts} attempts, repeats {c.eval_repeats}, greedy policies.",
                 f"Seeds: evaluation scenes {c.eval_scene_seeds}; pretraining seed {c.seed}; training scenes from 10000.",
                 "", "Rates in %, mean ± 95 % confidence half-width (Student t) over scenes x repeats.", ""]
        for heading, body in sections:
            lines += [f"## {heading}", "", body, ""]
        cli = (" ".join(sys.argv[1:]) if Path(sys.argv[0]).name in ("uncgrasp-ablate", "uncgrasp_ablate.py")
               else f"--experiment={c.experiment}")
        lines += [f"Command: `uncgrasp-ablate {cli}`", ""]
        path = self.out / "report.md"
        path.write_text("\n".join(lines))
        return path


def run_uncertainty(exp: Experiment) -> list[tuple[str, str]]:
    sections = []
    for critic in exp.cfg.critics:
        offline_path = exp.offline(critic)
        finals, curves = {"offline": exp.evaluate(f"{critic}_offline", offline_path)}, {}
        for exploration, uncertainty, schedule in UNCERTAINTY_METHODS:
            method = method_name(exploration, uncertainty, schedule)
            name = f"{critic}_{method.replace(' ', '_')}"
            run_dir = exp.online(name, offline_path, exploration, uncertainty, schedule)
            curves[method] = exp.curve(name, run_dir, finals["offline"])
            finals[method] = curves[method][-1]
        finals = {m: finals[m] for m in sorted(finals, key=TABLE_ORDER.index)}
        curves = {m: curves[m] for m in sorted(curves, key=TABLE_ORDER.index)}
        table = write_comparison(exp.out / critic, finals, curves, f"{critic.upper()}-ConvSACs: uncertainty type")
        sections.append((f"{critic.upper()}-ConvSACs (final checkpoint)", table + f"\n\n![final]({critic}/final.png) ![curves]({critic}/curves.png)"))
    return sections


def run_data(exp: Experiment) -> list[tuple[str, str]]:
    critic = exp.cfg.critics[0]
    offline_path = exp.offline(critic)
    offline = exp.evaluate(f"{critic}_offline", offline_path)
    name = f"{critic}_epistemic_adaptive"
    rows = exp.curve(name, exp.online(name, offline_path, "ucb", "epistemic", "cosine"), offline)
    write_comparison(exp.out, {f"step {r['step']}": r for r in rows}, {"epistemic adaptive": rows}, "amount of online data")
    from lerobot_uncgrasp.eval.pipeline import markdown_table

    table = markdown_table(rows, [("step", "online steps"), ("grasp_success_rate", "grasp success %"),
                                  ("grasp_success_rate_ci95", "± 95 % CI"), ("clearing_rate", "clearing %"),
                                  ("clearing_rate_ci95", "± 95 % CI"), ("attempts", "attempts")])
    return [(f"{critic.upper()} epistemic adaptive over online steps", table + "\n\n![curves](curves.png)")]


def run_quantiles(exp: Experiment) -> list[tuple[str, str]]:
    finals, curves = {}, {}
    for k in exp.cfg.quantiles:
        offline_path = exp.offline("qr", quantiles=k)
        offline = exp.evaluate(f"qr_k{k}_offline", offline_path)
        name = f"qr_k{k}_epistemic_adaptive"
        curves[f"K={k}"] = exp.curve(name, exp.online(name, offline_path, "ucb", "epistemic", "cosine"), offline)
        finals[f"K={k} offline"] = offline
        finals[f"K={k}"] = curves[f"K={k}"][-1]
    table = write_comparison(exp.out, finals, curves, "QR-ConvSACs: number of quantile heads")
    return [("QR heads (epistemic adaptive, final checkpoint)", table + "\n\n![final](final.png) ![curves](curves.png)")]


def run_ablation(cfg: AblateConfig) -> Path:
    exp = Experiment(cfg)
    runner = {"uncertainty": run_uncertainty, "data": run_data, "quantiles": run_quantiles}[cfg.experiment]
    titles = {"uncertainty": "Experiment 1: uncertainty type", "data": "Experiment 2: amount of online data",
              "quantiles": "Experiment 3: quantile heads"}
    path = exp.report(titles[cfg.experiment], runner(exp))
    print(path.read_text())
    return path
