"""Does each agent's bootstrap view of the pretraining batches keep the ensemble's disagreement?

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python docs/results/online_regime/offline_bootstrap.py \
        --policy_path=/work/runs/pretrain48/train_mv/checkpoints/last/pretrained_model \
        --dataset_root=/work/runs/pretrain48/dataset --steps=100 --out=docs/results/online_regime/offline_bootstrap.json

The online learners' pretraining part, in process: from the checkpoint, each of the N agents takes
`--steps` learner steps (fresh Adam, batch 12, as `uncgrasp-online --offline_fraction` does) on
pretraining batches drawn either from its own bootstrap view (`bootstrap`, the policy's Poisson(1)
weights) or uniformly (`none`, every agent the same distribution; the code before issue 11). The same
seeds in both. Then, on held-out hard bins of the twin, the agents' spread: the population std of
their Q over the valid pixels, at the greedy pixel, and at the pixel epistemic UCB (delta = 1) picks.
"""

from __future__ import annotations

import argparse
import copy
import functools
import json
from pathlib import Path

import numpy as np
import torch


def spread(policy, batches) -> dict[str, float]:
    """Mean over the bins: agents' Q std over valid pixels, at the greedy pixel, max; V_epi mean."""
    rows = []
    for batch in batches:
        with torch.no_grad():
            maps = policy.predict_maps(batch)
        valid = batch["observation.valid_mask"][0, 0] > 0.5
        std = maps["member_q"][0].std(dim=0, unbiased=False)
        q = torch.where(valid, maps["q"][0], torch.full_like(maps["q"][0], -torch.inf))
        greedy = int(q.reshape(-1).argmax())
        rows.append({"member_std_mean": float(std[valid].mean()), "member_std_greedy": float(std.reshape(-1)[greedy]),
                     "member_std_max": float(std[valid].max()), "v_epistemic_mean": float(maps["v_epistemic"][0][valid].mean()),
                     "q_best": float(q.max())})
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy_path", required=True)
    ap.add_argument("--dataset_root", required=True)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--scene_seeds", type=int, nargs="+", default=[910001, 910002, 910003, 910004])
    ap.add_argument("--camera", default="640x480")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)

    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.online import learner as learner_module
    from lerobot_uncgrasp.online.actor import make_grasp_env
    from lerobot_uncgrasp.online.policies import build_ensemble, make_processors
    from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy

    base = UncGraspPolicy.from_pretrained(args.policy_path).eval()
    cfg = base.config
    preprocessor, _ = make_processors(cfg, args.policy_path)
    cw, ch = (int(s) for s in args.camera.split("x"))
    env = make_grasp_env(UncGraspBinEnvConfig(task="hard", map_height=cfg.map_height, map_width=cfg.map_width,
                                              camera_width=cw, camera_height=ch))
    batches = []
    for seed in args.scene_seeds:
        env.reset(seed=seed)
        batches.append(preprocessor(env.unwrapped.last_maps.to_policy_batch()))
    env.close()
    result = {"policy_path": args.policy_path, "steps": args.steps, "scene_seeds": args.scene_seeds,
              "checkpoint": spread(base, batches)}
    print("checkpoint", json.dumps(result["checkpoint"]), flush=True)
    # Decode the pretraining frames once for all learners (read-only tensors).
    learner_module.load_offline_frames = functools.lru_cache(maxsize=1)(learner_module.load_offline_frames)
    for view in ("bootstrap", "none"):
        run_cfg = copy.deepcopy(cfg)
        run_cfg.bootstrap = "poisson" if view == "bootstrap" else "none"
        ensemble = build_ensemble(run_cfg, args.policy_path).eval()
        losses = []
        for j in range(cfg.ensemble_size):
            learner = learner_module.Learner(j, run_cfg, args.policy_path, replay=None, params=None, batch_size=12,
                                             offline_dataset={"root": args.dataset_root}, offline_fraction=1.0,
                                             seed=args.seed)
            for _ in range(args.steps):
                info = learner.train_step(learner.offline_batch())
            losses.append(info["loss"])
            ensemble.load_agent_state_dict(j, learner.policy.agent_state_dict(0))
        result[view] = {**spread(ensemble.eval(), batches), "last_loss_mean": float(np.mean(losses))}
        print(view, json.dumps(result[view]), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
