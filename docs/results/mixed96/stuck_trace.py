"""Trace a checkpoint's greedy grasps on one scene beside the heuristic labels: where does it aim, how do the
labels rate that spot, where is the labels' best, and did it hold?

    MUJOCO_GL=egl .venv/bin/python docs/results/mixed96/stuck_trace.py CHECKPOINT SCENE_SEED ATTEMPTS
"""

from __future__ import annotations

import sys

import numpy as np

from lerobot_uncgrasp.eval.run import LabelsGrasper, PolicyGrasper, _env_for, default_eval_env


def main(checkpoint: str, seed: int, attempts: int) -> None:
    grasper = PolicyGrasper(checkpoint)
    cfg = default_eval_env()
    cfg.map_height, cfg.map_width = grasper.map_shape
    env = _env_for(cfg, grasper.map_shape)
    env.reset(seed=seed)
    grasper.new_episode()
    for i in range(attempts):
        labels = LabelsGrasper().labels(env)
        action = grasper.act(env)
        if action is None:
            print(i, "no grasp")
            break
        r, c = grasper.policy.last_selection["pixel"][0].tolist()
        best = np.unravel_index(np.argmax(labels.q), labels.q.shape)
        _, _, terminated, truncated, info = env.step(action)
        print(f"{i}: pixel ({r}, {c}) Q {float(grasper.policy.last_selection['q'][0]):.2f} label {labels.q[r, c]:.2f} | "
              f"labels' best ({best[0]}, {best[1]}) {labels.q.max():.2f} | {info.get('object_class', '')} "
              f"{'held' if info.get('grasp_success') else 'failed'}")
        if terminated or truncated:
            break
    env.close()


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
