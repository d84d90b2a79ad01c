"""How good is a checkpoint's greedy pick by its own teacher's measure, on the first view of each scene?

    MUJOCO_GL=egl .venv/bin/python docs/results/offline_fit/pick_quality.py CHECKPOINT [regular|hard] [FIRST_SEED]

On 20 scenes from FIRST_SEED (default 910001, the held-out range) of the evaluation env at the
checkpoint's grid: the best label Q of the scene, the label Q at the policy's greedy pick and the
policy's Q there, the mean label Q of the policy's 10 best pixels, the mean |Q - label| over valid
cells, the bias Q - label on and off objects, and the share of scenes whose pick scores at least
0.8 of the labels' best; then the ensemble's spread at the pick against the map's, and the label Q at
the pessimistic picks argmax(Q - kappa * std_epistemic) for kappa in LCB_KAPPAS (does a spurious peak
stand where the members disagree?).
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from lerobot_uncgrasp.eval.run import LabelsGrasper, PolicyGrasper, _env_for, default_eval_env

LCB_KAPPAS = (0.5, 1.0, 2.0)


def main() -> None:
    checkpoint = sys.argv[1]
    task = sys.argv[2] if len(sys.argv) > 2 else "hard"
    first = int(sys.argv[3]) if len(sys.argv) > 3 else 910001
    grasper = PolicyGrasper(checkpoint)
    cfg = default_eval_env()
    cfg.task, (cfg.map_height, cfg.map_width) = task, grasper.map_shape
    env = _env_for(cfg, grasper.map_shape)
    rows, spread = [], []
    for seed in range(first, first + 20):
        env.reset(seed=seed)
        maps = env.unwrapped.last_maps
        labels = LabelsGrasper().labels(env)
        with torch.no_grad():
            out = grasper.policy.predict_maps(grasper.preprocessor(maps.to_policy_batch()))
        q, std = out["q"][0].numpy(), out["v_epistemic"][0].clamp_min(0).sqrt().numpy()
        valid, objects = maps.mask.astype(bool), labels.objects.astype(bool)
        scores = np.where(valid, q, -np.inf)
        r, c = np.unravel_index(np.argmax(scores), q.shape)
        lcb = [labels.q.ravel()[np.argmax(np.where(valid, q - k * std, -np.inf))] for k in LCB_KAPPAS]
        spread.append((std[r, c], std[valid & objects].mean() if (valid & objects).any() else np.nan, *lcb))
        top = np.argsort(scores.ravel())[::-1][:10]
        rows.append((labels.q.max(), labels.q[r, c], q[r, c], labels.q.ravel()[top].mean(), np.abs(q - labels.q)[valid].mean(),
                     (q - labels.q)[objects].mean(), (q - labels.q)[valid & ~objects].mean()))
    a = np.array(rows)
    print("label max {:.3f} | label Q at the pick {:.3f} (its Q {:.3f}) | label Q of the top 10 {:.3f} | |Q - label| {:.3f} | "
          "bias on objects {:+.3f}, off {:+.3f}".format(*tuple(a.mean(0))))
    print(f"scenes whose pick scores >= 0.8 of the labels' best: {np.mean(a[:, 1] >= 0.8 * a[:, 0]):.2f}")
    s = np.nanmean(np.array(spread), axis=0)
    print(f"member std at the pick {s[0]:.3f}, on objects {s[1]:.3f} | label Q at the LCB pick: "
          + ", ".join(f"kappa {k}: {v:.3f}" for k, v in zip(LCB_KAPPAS, s[2:], strict=True)))


if __name__ == "__main__":
    main()
