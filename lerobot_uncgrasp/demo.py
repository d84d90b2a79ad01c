"""The whole loop at small scale on the twin (the README's demo, `make demo`):

    uncgrasp-demo --output_dir=outputs/demo [--quick]      (or python -m lerobot_uncgrasp.demo)

1. pretraining data: regular bins rendered by the twin, heuristic labels (`uncgrasp-make-dataset`);
2. offline training with LeRobot's own trainer (`lerobot-train --config_path=configs/offline_mv.json`);
3. an online run with epistemic-adaptive UCB on hard bins (`uncgrasp-online`, Ray, N = 3 learners);
4. evaluation of offline against online on held-out hard scenes, with the oracle and a random
   grasp as references (`uncgrasp-eval`);
5. plots and a short Markdown report: <output_dir>/report.md.

Every step is skipped when its result is already there, so a rerun resumes. The scale is small
(a few minutes of training on 2 CPU cores): the demo shows the machinery, not the paper's numbers.
"""

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
from lerobot_uncgrasp.eval.pipeline import (
    cached_curve,
    cached_evaluate,
    ensure_dataset,
    run_online_strategy,
    train_offline,
    write_comparison,
)

logger = logging.getLogger(__name__)


# The scale of the fields left unset (None): the demo's, or with --quick an even smaller run (a
# smoke test of the whole loop). A value the user gives is kept either way.
SCALES = {
    "demo": {"num_scenes": 12, "offline_steps": 40, "online_steps": 48, "checkpoint_every": 24,
             "eval_num_objects": 17, "eval_max_attempts": 15},
    "quick": {"num_scenes": 4, "offline_steps": 4, "online_steps": 12, "checkpoint_every": 6,
              "eval_num_objects": 8, "eval_max_attempts": 4},
}


@dataclass
class DemoConfig:
    output_dir: Path = Path("outputs/demo")
    quick: bool = False  # the quick scale for every field left unset (see SCALES)
    num_scenes: int | None = None
    map_height: int = 48
    map_width: int = 64
    camera_height: int = 240
    camera_width: int = 320
    critic: str = "mv"
    offline_steps: int | None = None
    online_steps: int | None = None  # per learner; 48: 8 grasps at 6 steps per grasp
    checkpoint_every: int | None = None
    offline_fraction: float = 0.5  # online learner steps on pretraining batches (as uncgrasp-ablate)
    eval_scene_seeds: list[int] = field(default_factory=lambda: [900_001])
    eval_num_objects: int | None = None
    eval_max_attempts: int | None = None
    references: bool = True  # also evaluate the oracle and a random grasp
    seed: int = 0

    def __post_init__(self):
        self.output_dir = Path(self.output_dir)
        for name, value in SCALES["quick" if self.quick else "demo"].items():
            if getattr(self, name) is None:
                setattr(self, name, value)


def run_demo(cfg: DemoConfig) -> Path:
    out = cfg.output_dir
    out.mkdir(parents=True, exist_ok=True)
    timings = {}
    t = time.time()
    camera = (cfg.camera_height, cfg.camera_width)
    dataset = ensure_dataset(out / "pretrain_dataset", "local/uncgrasp_demo_pretrain", cfg.num_scenes,
                             (cfg.map_height, cfg.map_width), camera, seed=cfg.seed, log_dir=out / "logs")
    timings["1. pretraining data"] = time.time() - t

    t = time.time()
    offline_path = train_offline(out / "offline", dataset, "local/uncgrasp_demo_pretrain", cfg.critic, cfg.offline_steps)
    timings["2. offline training (lerobot-train)"] = time.time() - t

    t = time.time()
    cam = {"camera_height": cfg.camera_height, "camera_width": cfg.camera_width,
           "map_height": cfg.map_height, "map_width": cfg.map_width}
    online_env = UncGraspBinEnvConfig(task="hard", num_objects=10, max_num_objects=17, **cam)
    online_dir = out / "online"
    summary = run_online_strategy(online_dir, offline_path, online_env, "ucb", "epistemic", "cosine",
                                  online_steps=cfg.online_steps, checkpoint_every=cfg.checkpoint_every, seed=cfg.seed,
                                  offline_fraction=cfg.offline_fraction, offline_dataset_repo_id="local/uncgrasp_demo_pretrain",
                                  offline_dataset_root=str(dataset) if cfg.offline_fraction > 0 else None)
    timings["3. online run (uncgrasp-online)"] = time.time() - t

    t = time.time()
    eval_env = UncGraspBinEnvConfig(task="hard", num_objects=cfg.eval_num_objects, max_attempts=cfg.eval_max_attempts, **cam)
    seeds = cfg.eval_scene_seeds
    finals = {"offline": cached_evaluate(out / "eval" / "offline", str(offline_path), eval_env, seeds, label="offline")}
    rows = cached_curve(out / "eval" / "online_curve", online_dir, eval_env, seeds, method="online epistemic adaptive")
    curve = [{"step": 0, **{k: v for k, v in finals["offline"].items() if k != "per_episode"}}, *rows]
    finals["online epistemic adaptive"] = curve[-1]
    if cfg.references:
        for ref in ("oracle", "random"):
            finals[ref] = cached_evaluate(out / "eval" / ref, ref, eval_env, seeds, label=ref)
    timings["4. evaluation (uncgrasp-eval)"] = time.time() - t

    references = {k: finals[k] for k in ("oracle", "random") if k in finals}
    table = write_comparison(out / "results", finals, {"online epistemic adaptive": curve}, "demo: offline vs online",
                             references=references)
    maps = sorted((out / "eval").rglob("maps/*.png"))
    lines = [
        "# uncgrasp demo: offline pretraining, online epistemic-adaptive UCB, evaluation", "",
        f"Pretraining: {cfg.num_scenes} regular scenes on a {cfg.map_height}x{cfg.map_width} grid; "
        f"{cfg.offline_steps} offline steps of `lerobot-train` ({cfg.critic.upper()} critic, N = 3).",
        f"Online: {cfg.online_steps} learner steps per agent at 6 steps per grasp on hard bins of 10-17 objects, "
        f"{100 * cfg.offline_fraction:g} % of them on pretraining batches "
        f"({summary.get('grasps', '?')} grasps, {summary.get('grasps_per_minute', float('nan')):.1f} grasps/min, "
        f"achieved ratio {summary.get('achieved_ratio', float('nan')):.2f}, online success rate while exploring "
        f"{100 * summary.get('grasp_success_rate', float('nan')):.0f} %).",
        f"Evaluation: scene seed(s) {seeds}, {cfg.eval_num_objects} hard objects, {cfg.eval_max_attempts} attempts, greedy.",
        "", "This is a small-scale run on a CPU: it shows the whole loop working, not the paper's results "
        "(see `uncgrasp-ablate` for those experiments).", "",
        "## Results (rates in %)", "", table, "",
        "![final](results/final.png)", "", "![curve](results/curves.png)", "",
        "## Maps (reward map and normalised uncertainty maps)", "",
        *[f"![{p.stem}]({p.relative_to(out)})" for p in maps[:4]], "",
        "## Time per step (s)", "",
        "| step | seconds |", "|---|---|", *[f"| {k} | {v:.0f} |" for k, v in timings.items()], "",
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    print(report.read_text())
    return report


if __name__ == "__main__":  # `make demo` runs this module; the command itself is scripts/uncgrasp_demo.py
    from lerobot_uncgrasp.scripts.uncgrasp_demo import main

    main()
