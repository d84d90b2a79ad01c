"""How large is the UCB bonus against the Q gap? The measurement behind `UncGraspConfig.ucb_scale`.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python docs/results/ucb_scale/measure.py \
        --policy_path=/work/runs/pretrain48/train_mv/checkpoints/last/pretrained_model \
        --scene_seeds 910001 910002 910003 910004 910005 910006 910007 910008 910009 910010 \
        --decisions_per_scene=5 --out=docs/results/ucb_scale/mv48.json

On held-out hard bins the checkpoint acts greedily (as in evaluation, refused pixels excluded) for
`decisions_per_scene` grasps per scene; at every decision, over the candidate pixels, it records the
epistemic variance V and its square root (mean and max), the Q gaps (best vs 2nd, best vs 10th),
and for each candidate scale of the bonus U (`variance`: V, `std`: sqrt V, `normalised`: V / max V
on the map) with delta = `--delta`: the bonus at the pixel UCB picks, whether it differs from the
greedy pixel, the Q given up there (best Q minus its Q), its rank in Q, and the range of the bonus
over the 10 best-Q candidates (against q_gap_10: above it UCB re-ranks them by uncertainty, far
below it UCB only breaks ties).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

SCALES = ("variance", "std", "normalised")


def bonus_map(v: torch.Tensor, scale: str, candidates: torch.Tensor) -> torch.Tensor:
    from lerobot_uncgrasp.policy.uncertainty import ucb_bonus_map

    if scale == "normalised":  # the paper's figures: V over its maximum on the map
        vmax = torch.where(candidates, v, torch.zeros_like(v)).amax(dim=(-2, -1), keepdim=True)
        return v / vmax.clamp_min(1e-12)
    return ucb_bonus_map(v, scale)


def decision_row(maps: dict[str, torch.Tensor], candidates: torch.Tensor, delta: float) -> dict[str, float]:
    """One decision's figures (batch of one)."""
    from lerobot_uncgrasp.policy.uncertainty import selection_diagnostics

    q, v = maps["q"], maps["v_epistemic"]
    c = candidates
    qv, vv = q[c], v[c]
    top = qv.sort(descending=True).values
    row = {
        "candidates": int(c.sum()),
        "v_mean": float(vv.mean()), "v_max": float(vv.max()),
        "std_mean": float(vv.clamp_min(0).sqrt().mean()), "std_max": float(vv.clamp_min(0).sqrt().max()),
        "q_best": float(top[0]), "q_gap_2": float(top[0] - top[min(1, len(top) - 1)]),
        "q_gap_10": float(top[0] - top[min(9, len(top) - 1)]),
    }
    B, H, W = q.shape
    greedy = int(torch.where(c, q, torch.full_like(q, -torch.inf)).reshape(-1).argmax())
    for scale in SCALES:
        u = bonus_map(v, scale, c)
        flat = torch.where(c, q + delta * u, torch.full_like(q, -torch.inf)).reshape(-1)
        pick = int(flat.argmax())
        pixel = torch.tensor([[pick // W, pick % W]])
        d = selection_diagnostics(q, u, maps["member_q"], c, pixel, delta)
        row[f"{scale}_bonus"] = float(d["bonus_chosen"][0])
        row[f"{scale}_bonus_max"] = float(d["bonus_max"][0])
        row[f"{scale}_changed"] = float(pick != greedy)
        row[f"{scale}_q_given_up"] = float(d["q_gap_chosen"][0])
        row[f"{scale}_q_rank"] = int((qv > q.reshape(-1)[pick]).sum()) + 1
        row[f"{scale}_member_std"] = float(d["member_std"][0])
        top10 = u[c][qv.argsort(descending=True)[:10]]  # U at the 10 best-Q candidates
        row[f"{scale}_bonus_range_top10"] = float(delta * (top10.max() - top10.min()))
    return row


def summarise(rows: list[dict]) -> dict[str, float]:
    keys = [k for k in rows[0] if isinstance(rows[0][k], (int, float))]
    out = {"decisions": len(rows), "scenes": len({r["scene_seed"] for r in rows})}
    for k in keys:
        if k in ("scene_seed", "decision"):
            continue
        vals = np.array([r[k] for r in rows], dtype=float)
        vals = vals[np.isfinite(vals)]
        out[k] = float(vals.mean()) if vals.size else float("nan")
        if k.endswith(("_q_rank",)):
            out[k + "_median"] = float(np.median(vals))
    for scale in SCALES:
        out[f"{scale}_bonus_over_gap_10"] = out[f"{scale}_bonus"] / out["q_gap_10"] if out["q_gap_10"] > 0 else math.nan
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy_path", required=True)
    ap.add_argument("--rows_from", type=Path, help="summarise the rows a (cut) run printed to this log instead of running")
    ap.add_argument("--scene_seeds", type=int, nargs="+", default=list(range(910001, 910011)))
    ap.add_argument("--decisions_per_scene", type=int, default=5)
    ap.add_argument("--delta", type=float, default=1.0)
    ap.add_argument("--num_objects", type=int, default=17)
    ap.add_argument("--camera", default="640x480")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.rows_from is not None:
        rows = [json.loads(line) for line in args.rows_from.read_text().splitlines() if line.startswith('{"scene_seed"')]
        result = {"policy_path": args.policy_path, "delta": args.delta, "rows_from": str(args.rows_from),
                  "summary": summarise(rows), "rows": rows}
        args.out.write_text(json.dumps(result, indent=2))
        print(json.dumps(result["summary"], indent=2))
        return

    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.eval.run import PolicyGrasper
    from lerobot_uncgrasp.online.actor import make_grasp_env

    grasper = PolicyGrasper(args.policy_path)
    policy = grasper.policy
    H, W = grasper.map_shape
    cw, ch = (int(s) for s in args.camera.split("x"))
    env_cfg = UncGraspBinEnvConfig(task="hard", num_objects=args.num_objects, max_attempts=args.decisions_per_scene,
                                   map_height=H, map_width=W, camera_width=cw, camera_height=ch)
    env = make_grasp_env(env_cfg)
    rows = []
    try:
        for seed in args.scene_seeds:
            env.reset(seed=seed)
            grasper.new_episode()
            refused = torch.zeros(1, H, W, dtype=torch.bool)  # the pixels the policy now excludes too
            for n in range(args.decisions_per_scene):
                batch = grasper.preprocessor(env.unwrapped.last_maps.to_policy_batch())
                with torch.no_grad():
                    maps = policy.predict_maps(batch)
                    candidates = (batch["observation.valid_mask"][:, 0] > 0.5) & ~refused
                if not candidates.any():
                    break
                row = {"scene_seed": seed, "decision": n, **decision_row(maps, candidates, args.delta)}
                action = grasper.act(env)
                if action is None:
                    break
                _, _, terminated, truncated, info = env.step(action)
                row.update(refused=float(bool(info.get("refused"))), success=float(bool(info.get("grasp_success"))))
                if info.get("refused"):
                    r, c = policy.last_selection["pixel"][0].tolist()
                    refused[0, r, c] = True
                    grasper.refused()
                rows.append(row)
                print(json.dumps({k: (round(v, 5) if isinstance(v, float) else v) for k, v in row.items()}), flush=True)
                if terminated or truncated:
                    break
    finally:
        env.close()
    result = {"policy_path": args.policy_path, "delta": args.delta, "map": [H, W], "camera": args.camera,
              "scene_seeds": args.scene_seeds, "summary": summarise(rows), "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result["summary"], indent=2))


if __name__ == "__main__":
    main()
