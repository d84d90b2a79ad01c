"""Throughput of the online pipeline on this machine (N = 3, one actor, the twin).

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_online.py [--grasps 20] [--map 96x128] [--camera 640x480] \
        [--policy_path pretrained/offline-mv-n3-96x128-mixed] [--offline_dataset DS --offline_fraction 0.5] \
        [--learner_threads 2] [--old_learner_step] [--two_nodes] [--out docs/results/speed/bench_online.json]

Runs in the same process, so the ratios compare like with like:
  1. actors only (no learners, greedy): the grasp rate the twin and the acting policy allow;
  2. the full pipeline (UCB epistemic adaptive, 6 learner steps per grasp) with one learner process per
     agent (the baseline) and 3. with one learner for the whole ensemble (`ensemble_learner`), with one
     thread and with `--learner_threads`: grasps per minute, achieved training steps per grasp, the share
     of the run the actor waited on the learners;
  4. with --old_learner_step, per-agent learners on the full-map learner step (local_transition_loss=false);
  5. with --two_nodes, per-agent learners on a second Ray node simulated locally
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


def run(tmp: Path, name: str, learn: bool, grasps: int, map_shape, camera, policy_path=None, ray_address=None,
        learner_resources=None, actor_resources=None, policy_overrides=None, **online) -> dict:
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online.config import OnlineConfig
    from lerobot_uncgrasp.online.run import run_online
    from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig

    H, W = map_shape
    method = dict(exploration="ucb", uncertainty="epistemic", ucb_schedule="cosine", ucb_schedule_steps=6 * grasps,
                  **(policy_overrides or {}))
    if policy_path:
        from lerobot.configs.policies import PreTrainedConfig

        policy = PreTrainedConfig.from_pretrained(str(policy_path), cli_overrides=[f"--{k}={v}" for k, v in method.items()])
        policy.pretrained_path = Path(policy_path)
    else:
        policy = UncGraspConfig(map_height=H, map_width=W, **method)
    cfg = OnlineConfig(
        policy=policy,
        env=UncGraspBinEnvConfig(task="hard", num_objects=17, camera_width=camera[0], camera_height=camera[1],
                                 map_height=H, map_width=W),
        output_dir=tmp / name, learn=learn, explore=learn, collect_grasps=grasps,
        online_steps=6 * grasps, checkpoint_every=10**9, progress=False,
        ray_address=ray_address, learner_resources=learner_resources or {}, actor_resources=actor_resources or {},
        **online,
    )
    t = time.time()
    s = run_online(cfg)
    s["total_s_with_startup"] = time.time() - t
    return s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grasps", type=int, default=20)
    ap.add_argument("--map", default="96x128")
    ap.add_argument("--camera", default="640x480", help="camera width x height")
    ap.add_argument("--policy_path", default=None, help="an offline checkpoint to start from (default: a fresh policy)")
    ap.add_argument("--offline_dataset", default=None, help="a pretraining dataset whose frames the learners mix in")
    ap.add_argument("--offline_fraction", type=float, default=0.5)
    ap.add_argument("--learner_threads", type=int, default=2, help="also run the ensemble learner with this many threads")
    ap.add_argument("--old_learner_step", action="store_true",
                    help="also run the pipeline with the full-map learner step (local_transition_loss=false)")
    ap.add_argument("--two_nodes", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    map_shape = tuple(int(v) for v in args.map.split("x"))
    camera = tuple(int(v) for v in args.camera.split("x"))
    results = {}
    common = dict(map_shape=map_shape, camera=camera, policy_path=args.policy_path)
    mix = dict(offline_dataset_root=args.offline_dataset, offline_fraction=args.offline_fraction) if args.offline_dataset else {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results["actors_only"] = run(tmp, "actors_only", False, args.grasps, **common)
        results["per_agent_learners"] = run(tmp, "full", True, args.grasps, **common, **mix, ensemble_learner=False)
        results["ensemble_learner"] = run(tmp, "full_ensemble", True, args.grasps, **common, **mix, ensemble_learner=True)
        if args.learner_threads > 1:
            results[f"ensemble_learner_{args.learner_threads}_threads"] = run(
                tmp, "full_ensemble_threads", True, args.grasps, **common, **mix, ensemble_learner=True,
                learner_threads=args.learner_threads)
        if args.old_learner_step:
            results["per_agent_old_learner_step"] = run(tmp, "full_old", True, args.grasps, **common, **mix,
                                                        ensemble_learner=False, policy_overrides={"local_transition_loss": False})
        if args.two_nodes:
            from ray.cluster_utils import Cluster

            cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "resources": {"actor_node": 1},
                                                                    "node_ip_address": "127.0.0.1"})
            cluster.add_node(num_cpus=2, resources={"learner_node": 1}, node_ip_address="127.0.0.1")  # 3 learners x 0.5 CPU must fit
            try:
                results["learners_on_second_node"] = run(tmp, "two_nodes", True, args.grasps, **common, **mix,
                                                         ensemble_learner=False, ray_address=cluster.address,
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
    print(f"{'run':<32}{'grasps/min':>11}{'vs actors only':>16}{'vs per-agent':>14}{'steps/grasp':>13}"
          f"{'actor waits':>13}{'wall s':>8}{'learner data/model':>20}")
    per_agent = results["per_agent_learners"]["grasps_per_minute"]
    for name, s in results.items():
        model = s.get("learner_model_s") or float("nan")
        print(f"{name:<32}{s['grasps_per_minute']:>11.2f}{s['grasps_per_minute'] / base:>16.2f}"
              f"{s['grasps_per_minute'] / per_agent:>14.2f}{s['achieved_ratio']:>13.2f}"
              f"{s['actor_wait_s'] / s['wall_s']:>13.0%}{s['wall_s']:>8.0f}"
              f"{s.get('learner_data_s', float('nan')) / model:>20.2f}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
