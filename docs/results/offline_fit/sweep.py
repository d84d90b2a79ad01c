"""How fast does a config fit the heuristic labels? One policy trained on dense labels, scored in-sample and held out.

    .venv/bin/python docs/results/offline_fit/sweep.py NAME STEPS '{"critic_lr": 0.001, "actor_lr": 0.001}' \
        --train_root=TRAIN --heldout_roots regular=HELD_REGULAR hard=HELD_HARD >> sweep.jsonl

Trains `UncGraspPolicy` (one agent unless the overrides say `ensemble_size`, 48x64 from the data,
batch 12, augmentation as configured) on the frames of an `uncgrasp-make-dataset` folder with the
policy's own `forward`, and every STEPS/4 steps prints one JSON line per scoring: on the first 60
training frames and on each held-out folder, `pick` = label Q at the greedy pick / the scene's best
label Q (1: the policy picks what the labels rate best), `peak_bias` = mean (Q - label) where the
label exceeds 0.7 (how far the critic is below the labels' best grasps), `pick95` = the share of scenes
whose pick reaches 0.95 of the best, `qmax` and `tmax` = the largest Q and label Q per scene, `abs_err` = the mean
|Q - label| over the valid pixels. `--save DIR`
writes the policy as a pretrained_model folder that docs/results/twin/run_scenes.py evaluates.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
from compare_dense_crop import load  # noqa: E402

from lerobot_uncgrasp.constants import OBS_HEIGHT, OBS_MASK, TARGET_Q  # noqa: E402
from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors  # noqa: E402


@torch.no_grad()
def score(policy, pre, frames) -> dict[str, float]:
    policy.eval()
    out = {"pick": [], "pick95": [], "peak_bias": [], "qmax": [], "tmax": [], "abs_err": []}
    for start in range(0, len(frames[OBS_HEIGHT]), 8):
        batch = pre({k: v[start:start + 8] for k, v in frames.items()})
        maps = policy.predict_maps(batch)
        mask, target = batch[OBS_MASK][:, 0] > 0.5, batch[TARGET_Q]
        ranked = maps["q"] if policy.config.greedy_rotations == 1 else policy.greedy_q(batch)  # what a greedy pick ranks by
        flat = torch.where(mask, ranked, torch.full_like(ranked, -torch.inf)).flatten(1)
        best = target.flatten(1).max(1).values
        pick = target.flatten(1).gather(1, flat.argmax(1, keepdim=True))[:, 0] / best.clamp_min(1e-6)
        out["pick"].append(pick)
        out["pick95"].append((pick >= 0.95).float())
        out["peak_bias"].append((maps["q"] - target)[target > 0.7])
        out["qmax"].append(flat.max(1).values)
        out["tmax"].append(best)
        out["abs_err"].append((ranked - target).abs()[mask])
    policy.train()
    return {k: round(float(torch.cat(v).mean()), 4 if k == "abs_err" else 3) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("name")
    ap.add_argument("steps", type=int)
    ap.add_argument("overrides", nargs="?", default="{}", help="UncGraspConfig fields as JSON")
    ap.add_argument("--train_root", required=True)
    ap.add_argument("--heldout_roots", nargs="*", default=[], help="NAME=FOLDER")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", help="write the trained policy here as a pretrained_model folder (for run_scenes.py)")
    args = ap.parse_args()
    overrides = json.loads(args.overrides)
    train = load(args.train_root)
    heldout = {n: load(f) for n, f in (s.split("=", 1) for s in args.heldout_roots)}
    H, W = train[OBS_HEIGHT].shape[-2:]
    cfg = UncGraspConfig(map_height=H, map_width=W, ensemble_size=overrides.pop("ensemble_size", 1), device="cpu", **overrides)
    torch.manual_seed(args.seed)
    policy = UncGraspPolicy(cfg).train()
    pre, _ = make_uncgrasp_pre_post_processors(cfg)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    schedule = cfg.get_scheduler_preset()
    scheduler = schedule.build(optimizer, args.steps) if schedule is not None else None
    g = torch.Generator().manual_seed(args.seed)
    t0 = time.process_time()
    for step in range(1, args.steps + 1):
        idx = torch.randint(0, len(train[OBS_HEIGHT]), (12,), generator=g)
        loss, _ = policy.forward(pre({k: v[idx] for k, v in train.items()}))
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.grad_clip_norm)
        optimizer.step()
        if scheduler is not None:
            scheduler.step()
        if step % max(1, args.steps // 4) == 0:
            row = {"name": args.name, "step": step, "cpu_s": round(time.process_time() - t0),
                   "train": score(policy, pre, {k: v[:60] for k, v in train.items()}),
                   **{n: score(policy, pre, f) for n, f in heldout.items()}}
            print(json.dumps(row), flush=True)
    if args.save:
        policy.save_pretrained(args.save)
        for processor in make_uncgrasp_pre_post_processors(cfg):
            processor.save_pretrained(args.save)


if __name__ == "__main__":
    main()
