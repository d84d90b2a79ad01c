"""`uncgrasp-eval`'s protocol one scene at a time, for docs/results/twin/report.md on a busy machine.

    MUJOCO_GL=egl .venv/bin/python docs/results/twin/run_scenes.py oracle outputs/twin/oracle 910001,910002
    MUJOCO_GL=egl .venv/bin/python docs/results/twin/run_scenes.py oracle outputs/twin/oracle 910001,910002 --finalize

Runs `eval.run.run_episodes` with `default_eval_env()` (17 hard objects, 25 attempts, 640x480,
96x128) and `make_grasper(method)` on each seed (default 910001-910020) that has no saved episode
yet, pickling each `EpisodeResult` under OUT/episodes/ as it finishes, so a run cut short keeps its
scenes; then (or with --finalize only) writes metrics.json, episodes.csv and the plots from the
saved episodes of the given seeds with `eval.metrics.aggregate`, as `uncgrasp-eval` does.
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path

from lerobot_uncgrasp.eval.metrics import aggregate, write_episodes_csv
from lerobot_uncgrasp.eval.plots import plot_episode_outcomes, plot_per_class
from lerobot_uncgrasp.eval.run import default_eval_env, make_grasper, run_episodes


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("method", choices=["oracle", "labels", "random"])
    p.add_argument("out", type=Path)
    p.add_argument("seeds", nargs="?", default=",".join(str(s) for s in range(910001, 910021)))
    p.add_argument("--finalize", action="store_true", help="only aggregate the saved episodes")
    args = p.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    env_cfg = default_eval_env()
    saved = args.out / "episodes"
    saved.mkdir(parents=True, exist_ok=True)
    if not args.finalize:
        grasper = make_grasper(args.method, "cpu", 0)
        for seed in seeds:
            path = saved / f"{seed}.pkl"
            if path.exists():
                continue
            episode = run_episodes(grasper, env_cfg, [seed], 1, None, 0, args.method, progress=False)[0]
            path.write_bytes(pickle.dumps(episode))
            print(seed, episode.attempts, episode.successes, episode.objects_total, episode.objects_removed, flush=True)
    episodes = [pickle.loads((saved / f"{s}.pkl").read_bytes()) for s in seeds if (saved / f"{s}.pkl").exists()]
    metrics = {"method": args.method, "policy_path": args.method, "task": env_cfg.task, "num_objects": env_cfg.num_objects,
               "max_attempts": env_cfg.max_attempts, "scene_seeds": [e.scene_seed for e in episodes], "repeats": 1,
               **aggregate(episodes)}
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    write_episodes_csv(args.out / "episodes.csv", episodes, {"method": args.method})
    plot_episode_outcomes(args.out / "episodes.png", [e.outcomes for e in episodes], title=args.method)
    if metrics.get("per_class"):
        plot_per_class(args.out / "per_class.png", {args.method: metrics["per_class"]})
    print(f"{len(episodes)} scenes: success {metrics['grasp_success_rate']:.3f}, clearing {metrics['clearing_rate']:.3f}")


if __name__ == "__main__":
    main()
