"""Does the online actor exploit its critic? At each greedy pick, Q of the actor's own tilt against Q of the
labels' tilt at the same pixel, and how far the two tilts lie apart.

    MUJOCO_GL=egl .venv/bin/python docs/results/online_frames/action_probe.py CHECKPOINT [CHECKPOINT ...]

On the first view of the 20 held-out hard scenes 910001-910020 (the evaluation env at the checkpoint's grid),
per checkpoint: the mean over scenes of Q(pick, A_mu), Q(pick, label tilt), the label Q at the pick, the
angle between the actor's and the labels' approach axes there, and the same gap Q(A_mu) - Q(label tilt)
averaged over all object cells (is the actor's advantage local to the pick, or everywhere?). If online
learning makes Q(A_mu) rise above Q(label tilt) while the label Q at the pick falls, the actor has found
tilts where the critic extrapolates: the overestimation comes through the action, not the pixel.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from lerobot_uncgrasp.cell.workspace import approach_from_angles
from lerobot_uncgrasp.eval.run import LabelsGrasper, PolicyGrasper, _env_for, default_eval_env

SCENES = range(910001, 910021)


def probe(checkpoint: str) -> dict[str, float]:
    grasper = PolicyGrasper(checkpoint)
    cfg = default_eval_env()
    cfg.task, (cfg.map_height, cfg.map_width) = "hard", grasper.map_shape
    env = _env_for(cfg, grasper.map_shape)
    policy = grasper.policy
    rows = []
    for seed in SCENES:
        env.reset(seed=seed)
        maps = env.unwrapped.last_maps
        labels = LabelsGrasper().labels(env)
        with torch.no_grad():
            out, internals = policy._predict(grasper.preprocessor(maps.to_policy_batch()))
            label_action = torch.from_numpy(labels.action)[None, None].to(internals["state_features"])
            q_label_tilt = policy._critic_q(policy.model.critic(internals["state_features"], label_action)).mean(dim=1)[0]
        q, actor_action = out["q"][0].numpy(), out["action_map"][0].numpy()
        q_label_tilt = q_label_tilt.numpy()
        valid, objects = maps.mask.astype(bool), labels.objects.astype(bool)
        r, c = np.unravel_index(np.argmax(np.where(valid, q, -np.inf)), q.shape)
        axis_actor = approach_from_angles(*actor_action[:, r, c])
        axis_label = approach_from_angles(*labels.action[:, r, c])
        angle = float(np.degrees(np.arccos(np.clip(axis_actor @ axis_label, -1.0, 1.0))))
        on = valid & objects
        rows.append((q[r, c], q_label_tilt[r, c], labels.q[r, c], angle, (q - q_label_tilt)[on].mean()))
    a = np.array(rows).mean(axis=0)
    return dict(zip(("q_actor_tilt", "q_label_tilt", "label_q", "tilt_gap_deg", "q_gap_on_objects"), a.tolist(), strict=True))


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print("| checkpoint | Q(pick, A_mu) | Q(pick, label tilt) | label Q at pick | tilt gap [deg] | Q(A_mu) - Q(label tilt) on objects |")
    print("| --- | --- | --- | --- | --- | --- |")
    for checkpoint in sys.argv[1:]:
        p = probe(checkpoint)
        print(f"| {checkpoint} | {p['q_actor_tilt']:.3f} | {p['q_label_tilt']:.3f} | {p['label_q']:.3f} | "
              f"{p['tilt_gap_deg']:.1f} | {p['q_gap_on_objects']:+.3f} |", flush=True)


if __name__ == "__main__":
    main()
