"""Throughput of the online pipeline on this machine (N = 3 learners, one actor, the twin).

    .venv/bin/python benchmarks/bench_online.py [--grasps 12] [--map 48x64] [--camera 320x240] [--old_learner_step]
        [--two_nodes] [--out results/bench_online.json]

Three runs, measured in the same process so the ratios compare like with like:
  1. actors only (strategy `offline`, no learners): the grasp rate the twin and the acting policy allow;
  2. the full pipeline (UCB epistemic adaptive, 6 learner steps per grasp): grasps per minute, achieved
     training steps per grasp, the time the actor waited on the learners;
  3. with --two_nodes, the same with the learners on a second Ray node simulated locally
     (`ray.cluster_utils.Cluster`; same CPUs, so it shows the cost of crossing nodes, not a speed-up).
"""

import argparse
import json
import logging
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


def run(tmp: Path, name: str, strategy: str, grasps: int, map_shape, ray_address=None, learner_resources=None,
        actor_resources=None, camera=(320, 240), policy_overrides=None) -> dict:
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.online.run import run_online
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

    H, W = map_shape
    cfg = OnlineConfig(
        policy=UncGraspConfig(map_height=H, map_width=W, **(policy_overrides or {})),
        env=UncGraspBinEnvConfig(task="hard", num_objects=17, camera_width=camera[0], camera_height=camera[1],
                                 map_height=H, map_width=W),
        output_dir=tmp / name, strategy=strategy, uncertainty="epistemic", ucb_schedule="cosine",
        online_steps=6 * grasps, offline_grasps=grasps, checkpoint_every=10**9, progress=False,
        ray_address=ray_address, learner_resources=learner_resources or {}, actor_resources=actor_resources or {},
    )
    t = time.time()
    s = run_online(cfg)
    s["total_s_with_startup"] = time.time() - t
    return s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grasps", type=int, default=12)
    ap.add_argument("--map", default="48x64")
    ap.add_argument("--camera", default="320x240", help="camera width x height")
    ap.add_argument("--old_learner_step", action="store_true",
                    help="also run the pipeline with the full-map learner step (local_transition_loss=false)")
    ap.add_argument("--two_nodes", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    map_shape = tuple(int(v) for v in args.map.split("x"))
    camera = tuple(int(v) for v in args.camera.split("x"))
    results = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results["actors_only"] = run(tmp, "actors_only", "offline", args.grasps, map_shape, camera=camera)
        results["full_pipeline"] = run(tmp, "full", "ucb", args.grasps, map_shape, camera=camera)
        if args.old_learner_step:
            results["full_pipeline_old_learner_step"] = run(tmp, "full_old", "ucb", args.grasps, map_shape, camera=camera,
                                                            policy_overrides={"local_transition_loss": False})
        if args.two_nodes:
            from ray.cluster_utils import Cluster

            cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "resources": {"actor_node": 1},
                                                                    "node_ip_address": "127.0.0.1"})
            cluster.add_node(num_cpus=2, resources={"learner_node": 1}, node_ip_address="127.0.0.1")  # 3 learners x 0.5 CPU must fit
            try:
                results["learners_on_second_node"] = run(tmp, "two_nodes", "ucb", args.grasps, map_shape,
                                                         ray_address=cluster.address,
                                                         learner_resources={"learner_node": 0.01},
                                                         actor_resources={"actor_node": 0.01})
            except Exception as e:  # keep the single-node figures
                print(f"two-node run failed: {type(e).__name__}: {e}")
            finally:
                import ray

                ray.shutdown()
                cluster.shutdown()
    base = results["actors_only"]["grasps_per_minute"]
    print(f"\nonline pipeline, N = 3, maps {args.map}, {args.grasps} grasps per run, hard bins of 17 objects")
    print(f"{'run':<32}{'grasps/min':>11}{'vs actors only':>16}{'steps/grasp':>13}{'actor wait s':>14}{'wall s':>8}"
          f"{'learner data/model':>20}")
    for name, s in results.items():
        model = s.get("learner_model_s") or float("nan")
        print(f"{name:<32}{s['grasps_per_minute']:>11.2f}{s['grasps_per_minute'] / base:>16.2f}"
              f"{s['achieved_ratio']:>13.2f}{s['actor_wait_s']:>14.1f}{s['wall_s']:>8.0f}"
              f"{s.get('learner_data_s', float('nan')) / model:>20.2f}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
