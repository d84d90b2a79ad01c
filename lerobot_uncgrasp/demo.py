"""The method on the twin in minutes (the README's demo, `make demo`):

    uncgrasp-demo --output_dir=outputs/demo [--quick]      (or python -m lerobot_uncgrasp.demo)

1. the shipped offline policy (`pretrained/`, resolved from its Hub repo id; the shipped copy when
   the Hub cannot be reached) evaluated on held-out bins of transparent objects (`uncgrasp-eval`), beside
   the same policy after the paper's 3000 online steps (`paper_scale_path`), the heuristic labels, the
   oracle and a random grasp, while `uncgrasp-make-dataset` makes pretraining frames by the policy's own
   recipe: side by side, one process per core;
2. online epistemic-adaptive UCB learning from it on other bins of the same kind (`uncgrasp-online`, Ray,
   N = 3), half of the learner steps on those frames;
3. the online checkpoints evaluated on the same held-out bins;
4. a Markdown report: the table with 95 % confidence intervals, the learning curve, per-class bars,
   and the reward / uncertainty maps of the same scene before and after online learning.

Every step is skipped when its result is already there, so a rerun resumes. The scale fits a few
minutes on 2 CPU cores; whether online learning gains beyond the evaluation's noise at that scale
is measured and said in the report, not assumed.
"""

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

from lerobot_uncgrasp.envs.configs import BIN_TASKS, UncGraspBinEnvConfig
from lerobot_uncgrasp.eval.metrics import paired_difference
from lerobot_uncgrasp.eval.pipeline import (
    cached_curve,
    cached_evaluate,
    ensure_dataset,
    evaluation_pool,
    run_online_strategy,
    write_comparison,
)
from lerobot_uncgrasp.eval.plots import plot_per_class
from lerobot_uncgrasp.eval.run import curve_row, curve_step_dir
from lerobot_uncgrasp.hub.shipped import SHIPPED_OFFLINE_MV_96_14K, SHIPPED_ONLINE_MV_96_14K
from lerobot_uncgrasp.hub.transfer import resolve_pretrained

logger = logging.getLogger(__name__)

REFERENCES = ("labels", "oracle", "random")
ONLINE_METHOD = "online epistemic adaptive"
# The shipped offline policy's pretraining recipe (docs/results/mixed96): configs/make_dataset.json with these.
FRAMES_REPO_ID = "local/uncgrasp_demo_frames"
FRAMES_SEED = 1
FRAMES_RECIPE = ["--object_set=mixed", "--max_objects=17", "--store_camera_frames=false"]
PAPER_SCALE_METHOD = "epistemic adaptive, 3000 steps (shipped)"
# Why the demo's bins hold what they hold, for the report.
TASK_NOTES = {
    "transparent": (
        "The bins hold transparent objects (clear boxes and jars), the hard class whose depth the D415 misses: the "
        "heuristic labels that the offline policy learned from misjudge them, so this is where online learning has "
        "the most to correct, and where a few minutes of it show. On the benchmark's 60 held-out hard scenes of 17 "
        "mixed hard objects (docs/results/offline_data, sections 8-9), three 3000-step runs from this policy raise the "
        "success of its grasps on transparent objects from 47.6 % to 74.2 % (pooled), and its success over all classes "
        "by +4.9 ± 2.7 points (paired, 3 runs × 60 scenes): on mixed bins the gain is smaller and takes the paper's "
        "3000 steps (10-12 min alone on 2 cores)."),
    "hard": (
        "The bins hold the hard set (transparent, curved and irregular objects). On the benchmark's 60 held-out hard "
        "scenes of 17 objects (docs/results/offline_data, sections 8-9), three 3000-step runs from the shipped offline "
        "policy gain +4.9 ± 2.7 points of success over it, paired; that gain takes the paper's 3000 steps (10-12 min "
        "alone on 2 cores), and a few hundred steps on a few scenes cannot separate it from the noise."),
}

# The scale of the fields left unset (None): the demo's, or with --quick a smoke test of the whole loop.
# A value the user gives is kept either way. Evaluation scenes come from the twin benchmark's held-out
# range (docs/results/twin): never used for training or by the tests.
SCALES = {
    "demo": {"online_steps": 300, "checkpoint_every": 150, "eval_scene_seeds": list(range(910001, 910041)),
             "eval_num_objects": 10, "eval_max_attempts": 12, "frame_scenes": 60},
    "quick": {"online_steps": 12, "checkpoint_every": 6, "eval_scene_seeds": [910001],
              "eval_num_objects": 4, "eval_max_attempts": 3, "frame_scenes": 2},
}


@dataclass
class DemoConfig:
    output_dir: Path = Path("outputs/demo")
    quick: bool = False  # the quick scale for every field left unset (see SCALES)
    policy_path: str = SHIPPED_OFFLINE_MV_96_14K  # a Hub repo id, a shipped id, or a local pretrained_model folder
    # The same policy after the paper's 3000 online steps (hours here, so shipped, with the command that
    # made it): evaluated on the same bins, it shows the gain that the demo's few minutes cannot. None: skip.
    paper_scale_path: str | None = SHIPPED_ONLINE_MV_96_14K
    # The twin's object set for the online and the evaluation bins (BIN_TASKS). Transparent: where online
    # learning gains within the demo's minutes (TASK_NOTES); "hard" is the benchmark's mix.
    task: str = "transparent"
    camera_height: int = 480  # the camera the shipped policy was trained with
    camera_width: int = 640
    online_steps: int | None = None  # per learner, at 6 steps per grasp
    checkpoint_every: int | None = None
    online_num_objects: int = 10
    # Pretraining frames in the online learner steps, the regime of every online gain measured here
    # (docs/results/online_frames): `frame_scenes` bins made by the shipped policy's own dataset recipe
    # (mixed objects, seed 1: its first bins), and `offline_fraction` of the learner steps on them. 0: none.
    frame_scenes: int | None = None
    offline_fraction: float = 0.5
    eval_scene_seeds: list[int] | None = None
    eval_num_objects: int | None = None
    eval_max_attempts: int | None = None
    references: bool = True  # also evaluate the heuristic labels, the oracle and a random grasp
    workers: int = 2  # evaluation processes side by side (one per core)
    seed: int = 0

    def __post_init__(self):
        self.output_dir = Path(self.output_dir)
        for name, value in SCALES["quick" if self.quick else "demo"].items():
            if getattr(self, name) is None:
                setattr(self, name, value)
        if not 0.0 <= self.offline_fraction <= 1.0 or self.frame_scenes < 0:
            raise ValueError(f"Need 0 <= offline_fraction <= 1 and frame_scenes >= 0, got {self.offline_fraction}, {self.frame_scenes}")
        if self.online_steps < 1 or self.checkpoint_every < 1:
            raise ValueError(f"online_steps and checkpoint_every must be >= 1, got {self.online_steps}, {self.checkpoint_every}")
        if not self.eval_scene_seeds:
            raise ValueError("eval_scene_seeds is empty: the demo needs at least one held-out scene")
        if self.task not in BIN_TASKS:
            raise ValueError(f"task must be one of {BIN_TASKS}, got {self.task!r}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")


def _map_shape(policy_dir: Path) -> tuple[int, int]:
    config = json.loads((policy_dir / "config.json").read_text())
    return int(config["map_height"]), int(config["map_width"])


def _gain_sentence(before: dict, after: dict, key: str = "grasp_success_rate", name: str = "grasp success") -> str:
    """Whether online learning moved the rate `key` beyond the evaluation's noise (non-overlapping 95 % CIs)."""
    b, a = before[key], after[key]
    bh, ah = before.get(f"{key}_ci95", float("nan")), after.get(f"{key}_ci95", float("nan"))
    gain = 100 * (a - b)
    if math.isnan(bh) or math.isnan(ah):
        return (f"Online learning changed {name} by {gain:+.1f} points ({100 * b:.1f} % → {100 * a:.1f} %) on "
                "one scene: no confidence interval, so no gain can be claimed.")
    separated = (a - ah) > (b + bh) or (a + ah) < (b - bh)
    verdict = "beyond the evaluation's noise (the 95 % intervals do not overlap)" if separated else (
        "within the evaluation's noise (the 95 % intervals overlap): no gain is shown at this scale")
    sentence = (f"Online learning changed {name} by {gain:+.1f} points ({100 * b:.1f} ± {100 * bh:.1f} % → "
                f"{100 * a:.1f} ± {100 * ah:.1f} %), {verdict}.")
    mean, half, pairs = paired_difference(before, after, key)
    if pairs >= 2 and not math.isnan(half):
        beyond = "excludes" if abs(mean) > half else "includes"
        sentence += (f" Paired scene by scene ({pairs} scenes, each policy on the same bin): {100 * mean:+.1f} ± "
                     f"{100 * half:.1f} points, an interval that {beyond} zero.")
    return sentence


def _seed_range(seeds: list[int]) -> str:
    consecutive = list(seeds) == list(range(seeds[0], seeds[0] + len(seeds)))
    return f"{seeds[0]}-{seeds[-1]}" if consecutive and len(seeds) > 2 else str(list(seeds))


def _attempts_sentence(before: dict, after: dict, steps: int) -> str:
    """What the rates are made of: attempts, picks and failures over all scenes, before and after."""
    def counts(m: dict) -> str:
        return f"{m['attempts']} attempts, {m['successes']} objects picked, {m['attempts'] - m['successes']} failures"

    return f"Over all scenes: offline {counts(before)}; after {steps} online steps {counts(after)}."


def run_demo(cfg: DemoConfig) -> Path:
    out = cfg.output_dir
    out.mkdir(parents=True, exist_ok=True)
    timings = {}
    policy_dir = resolve_pretrained(cfg.policy_path)  # a Hub repo id: its download, or the shipped copy offline
    map_height, map_width = _map_shape(policy_dir)
    cam = {"camera_height": cfg.camera_height, "camera_width": cfg.camera_width,
           "map_height": map_height, "map_width": map_width}
    eval_env = UncGraspBinEnvConfig(task=cfg.task, num_objects=cfg.eval_num_objects, max_attempts=cfg.eval_max_attempts, **cam)
    seeds = cfg.eval_scene_seeds
    paper_dir = resolve_pretrained(cfg.paper_scale_path) if cfg.paper_scale_path else None
    evaluations = {"offline": (out / "eval" / "offline", str(policy_dir))}
    if paper_dir is not None:
        evaluations[PAPER_SCALE_METHOD] = (out / "eval" / "paper_scale", str(paper_dir))
    if cfg.references:
        evaluations.update({ref: (out / "eval" / ref, ref) for ref in REFERENCES})

    with evaluation_pool(cfg.workers) as pool:
        t = time.time()
        frames = {}
        frames_job = None
        if cfg.frame_scenes and cfg.offline_fraction > 0:
            frames_job = pool.submit(ensure_dataset, out / "frames", FRAMES_REPO_ID, cfg.frame_scenes, (map_height, map_width),
                                     (cfg.camera_height, cfg.camera_width), seed=FRAMES_SEED, extra=FRAMES_RECIPE)
        jobs = {name: pool.submit(cached_evaluate, path, policy, eval_env, seeds, label=name)
                for name, (path, policy) in evaluations.items()}
        if frames_job is not None:
            frames = {"offline_dataset_root": str(frames_job.result()), "offline_dataset_repo_id": FRAMES_REPO_ID,
                      "offline_fraction": cfg.offline_fraction}
        # Every evaluation ends before online learning starts: its learners need both cores.
        finals = {name: job.result() for name, job in jobs.items()}
        timings[f"1. before online learning: {len(jobs)} evaluations and the pretraining frames, {cfg.workers} side by side"] = time.time() - t

        t = time.time()
        online_env = UncGraspBinEnvConfig(task=cfg.task, num_objects=cfg.online_num_objects, **cam)
        online_dir = out / "online"
        summary = run_online_strategy(online_dir, policy_dir, online_env, "ucb", "epistemic", "cosine",
                                      online_steps=cfg.online_steps, checkpoint_every=cfg.checkpoint_every, seed=cfg.seed,
                                      **frames)
        timings["2. online learning (uncgrasp-online)"] = time.time() - t

        t = time.time()
        curve_dir = out / "eval" / "online_curve"
        rows = cached_curve(curve_dir, online_dir, eval_env, seeds, method=ONLINE_METHOD, executor=pool)
        timings["3. online checkpoints on the same bins, side by side"] = time.time() - t
    curve = [curve_row(0, finals["offline"]), *rows]
    # The last checkpoint's own metrics, with its episodes, so that it pairs with the offline policy scene by scene.
    finals[ONLINE_METHOD] = json.loads((curve_step_dir(curve_dir, rows[-1]["step"]) / "metrics.json").read_text())

    references = {k: finals[k] for k in REFERENCES if k in finals}
    table = write_comparison(out / "results", finals, {ONLINE_METHOD: curve}, "demo: offline vs online",
                             references=references)
    per_class = {m: r["per_class"] for m, r in finals.items() if r.get("per_class")}
    if per_class:
        plot_per_class(out / "results" / "per_class.png", per_class, title=f"per class, held-out {cfg.task} bins")
    last_step = rows[-1]["step"]
    before_maps = sorted((out / "eval" / "offline" / "maps").glob("*.png"))[:1]
    after_maps = sorted((curve_step_dir(curve_dir, last_step) / "maps").glob("*.png"))[:1]
    lines = [
        "# uncgrasp demo: the shipped offline policy, online epistemic-adaptive UCB, evaluation", "",
        f"Policy: `{cfg.policy_path}` (offline MV ConvSAC, N = 3, {map_height}×{map_width} maps; loaded from `{policy_dir}`).",
        f"Online: {cfg.online_steps} learner steps per agent at 6 steps per grasp on {cfg.task} bins of {cfg.online_num_objects} "
        f"objects ({summary.get('grasps', '?')} grasps, {summary.get('grasps_per_minute', float('nan')):.1f} grasps/min, "
        f"success while exploring {100 * summary.get('grasp_success_rate', float('nan')):.0f} %); "
        + (f"{100 * cfg.offline_fraction:g} % of the learner steps on the pretraining frames of {cfg.frame_scenes} bins."
           if frames else "no pretraining frames in the learner steps."),
        f"Evaluation: held-out scene seeds {_seed_range(seeds)}, {cfg.eval_num_objects} {cfg.task} objects, up to "
        f"{cfg.eval_max_attempts} attempts (the policy stops earlier when no grasp is worth trying), "
        f"greedy, {cfg.camera_width}×{cfg.camera_height} camera. Rates are means over scenes with 95 % confidence "
        "half-widths (Student t).", "",
        f"After {cfg.online_steps} online steps (this run): " + _gain_sentence(finals["offline"], finals[ONLINE_METHOD]),
        *([f"After 3000 online steps (`{cfg.paper_scale_path}`, loaded from `{paper_dir}`; made by the command in "
           "docs/results/offline_data/report.md section 8, run s0): "
           + _gain_sentence(finals["offline"], finals[PAPER_SCALE_METHOD])] if PAPER_SCALE_METHOD in finals else []),
        f"Clearing (the share of the bin's objects removed), after {cfg.online_steps} steps: "
        + _gain_sentence(finals["offline"], finals[ONLINE_METHOD], "clearing_rate", "clearing"),
        _attempts_sentence(finals["offline"], finals[ONLINE_METHOD], cfg.online_steps), "",
        TASK_NOTES.get(cfg.task, ""), "",
        "## Results (rates in %)", "", table, "",
        "![final](results/final.png)", "", "![curve](results/curves.png)", "",
        *(["![per class](results/per_class.png)", ""] if per_class else []),
        "## Reward map and normalised uncertainty maps, the same scene before and after online learning", "",
        *[f"before: ![before]({p.relative_to(out)})" for p in before_maps], "",
        *[f"after {last_step} steps: ![after]({p.relative_to(out)})" for p in after_maps], "",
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
