"""Grasp success and clearing rate of the offline stage on regular and hard bins, with references.

    MUJOCO_GL=egl python benchmarks/eval_offline.py --checkpoint=outputs/train/offline_mv/checkpoints/last/pretrained_model \
        --output_dir=outputs/eval/offline

Methods, all on the same predefined scenes (`uncgrasp-eval`'s protocol: 17 objects, up to 25
attempts, a scene is its seed): the offline policy (greedy), the heuristic labels used as a
policy (grasp at the best `target.q` cell along `target.action`: what the pretraining imitates),
and the twin's ground-truth oracle. Writes one metrics.json per method and task, and a summary.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lerobot_uncgrasp.datasets.labels import LabelConfig, best_label_grasp, heuristic_labels
from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
from lerobot_uncgrasp.eval.metrics import aggregate
from lerobot_uncgrasp.eval.run import DEFAULT_SCENE_SEEDS, evaluate, run_episodes


class LabelGrasper:
    """The heuristic labels as a policy: background subtraction + normal spread, no learning."""

    def __init__(self, map_shape: tuple[int, int] | None = None, config: LabelConfig | None = None):
        self.map_shape = map_shape
        self.config = config or LabelConfig()
        self._background = None

    def act(self, env) -> np.ndarray | None:
        scene = env.unwrapped.scene
        if self._background is None:
            bg = scene.empty_bin_maps()
            self._background = np.where(bg.mask, bg.height, np.nan).astype(np.float32)
        maps = env.unwrapped.last_maps
        labels = heuristic_labels(maps, scene.grid.cell_size, self._background, self.config)
        if labels.q.max() <= 0:
            return None
        action, _ = best_label_grasp(labels, maps, scene.grid)
        return action


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default=None, help="pretrained_model folder of the offline policy")
    ap.add_argument("--output_dir", default="outputs/eval/offline")
    ap.add_argument("--tasks", nargs="+", default=["regular", "hard"])
    ap.add_argument("--scene_seeds", nargs="+", type=int, default=[*DEFAULT_SCENE_SEEDS, 900_003])
    ap.add_argument("--methods", nargs="+", default=["policy", "labels", "oracle"])
    ap.add_argument("--map_height", type=int, default=96)
    ap.add_argument("--map_width", type=int, default=128)
    args = ap.parse_args()

    out = Path(args.output_dir)
    summary = {}
    for task in args.tasks:
        env_cfg = UncGraspBinEnvConfig(task=task, num_objects=17, max_attempts=25, map_height=args.map_height,
                                       map_width=args.map_width)
        for method in args.methods:
            folder = out / f"{method}_{task}"
            if method == "policy":
                if not args.checkpoint:
                    continue
                metrics = evaluate(args.checkpoint, env_cfg, args.scene_seeds, folder, map_scenes=1, label="offline policy")
            elif method == "oracle":
                metrics = evaluate("oracle", env_cfg, args.scene_seeds, folder, map_scenes=0)
            elif method == "labels":
                episodes = run_episodes(LabelGrasper((args.map_height, args.map_width)), env_cfg, args.scene_seeds, label="labels")
                metrics = {"method": "heuristic labels", "task": task, "scene_seeds": args.scene_seeds, **aggregate(episodes)}
                folder.mkdir(parents=True, exist_ok=True)
                (folder / "metrics.json").write_text(json.dumps(metrics, indent=2))
            else:
                raise ValueError(f"Unknown method {method!r}")
            summary[f"{method}/{task}"] = {k: metrics[k] for k in ("grasp_success_rate", "clearing_rate", "attempts", "successes",
                                                                   "objects_total", "objects_removed")}
            print(method, task, json.dumps(summary[f"{method}/{task}"]), flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
