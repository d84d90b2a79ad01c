"""One paper-scale online run from an offline checkpoint, as the ablation runs it (`eval.pipeline.run_online_strategy`).

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python docs/results/online_curve/run_online.py CHECKPOINT OUT \
        --exploration ucb --uncertainty epistemic --schedule cosine --steps 3000 --every 500 --seed 0 --map 48 64

Online bins as configs/online_*.json: 10-17 hard objects, 25 attempts, training scene seeds from 10000
(never the evaluation's 910001-910020), the default 640x480 camera; N = 3 learners, batch 12, 6 steps per
grasp, the learning rate of the checkpoint's config. Resumes a run cut short.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
from lerobot_uncgrasp.eval.pipeline import learning_rate_overrides, run_online_strategy
from lerobot_uncgrasp.online.learner import MIXED_PRECISIONS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--exploration", default="ucb", choices=["ucb", "sac"])
    ap.add_argument("--uncertainty", default="epistemic", choices=["epistemic", "aleatoric", "total"])
    ap.add_argument("--schedule", default="cosine", choices=["fixed", "cosine"])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--every", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--map", nargs=2, type=int, default=[96, 128], metavar=("H", "W"))
    ap.add_argument("--offline_dataset", default=None, help="a pretraining dataset folder to mix into the learner steps")
    ap.add_argument("--offline_fraction", type=float, default=0.0, help="the share of learner steps on its dense frames")
    ap.add_argument("--lr", type=float, default=None, help="the learners' actor and critic lr (default: the checkpoint's)")
    ap.add_argument("--policy_override", action="append", default=[], metavar="FIELD=VALUE",
                    help="an UncGraspConfig field over the checkpoint's, repeatable (e.g. nll_beta=1.0)")
    ap.add_argument("--ensemble_learner", action="store_true", help="one learner process for the whole ensemble (the default)")
    ap.add_argument("--per_agent_learners", action="store_true", help="one learner process per agent")
    ap.add_argument("--learner_threads", type=int, default=None, help="torch threads per learner process")
    ap.add_argument("--clear_depth", action="store_true",
                    help="the camera ablation: the actors' D415 model sees clear objects (--env.depth_sees_clear_objects)")
    ap.add_argument("--mixed_precision", default="no", choices=MIXED_PRECISIONS, help="the learners' forward pass")
    args = ap.parse_args()
    env = UncGraspBinEnvConfig(task="hard", num_objects=10, max_num_objects=17, max_attempts=25,
                               map_height=args.map[0], map_width=args.map[1], depth_sees_clear_objects=args.clear_depth)
    mix = dict(offline_dataset_root=args.offline_dataset, offline_fraction=args.offline_fraction) if args.offline_dataset else {}
    mix.update(learner_threads=args.learner_threads, mixed_precision=args.mixed_precision)
    if args.ensemble_learner or args.per_agent_learners:
        mix["ensemble_learner"] = not args.per_agent_learners
    summary = run_online_strategy(args.out, args.checkpoint, env, args.exploration, args.uncertainty, args.schedule,
                                  online_steps=args.steps, checkpoint_every=args.every, seed=args.seed,
                                  policy_overrides=[*learning_rate_overrides(args.lr),
                                                    *(f"--{o}" for o in args.policy_override)] or None, **mix)
    print({k: summary[k] for k in summary if not isinstance(summary[k], (dict, list))})


if __name__ == "__main__":
    main()
