"""Replay the oracle on held-out scenes and print each failed attempt with the oracle's prediction.

    MUJOCO_GL=egl .venv/bin/python docs/results/twin/replay_failures.py 910017,910014,910009

The default evaluation env (17 hard objects, 25 attempts, 640x480, 96x128) and `oracle_action`
directly (no blind-press limit): per failed attempt the object, its class, whether a hold / a seal
was predicted (or why not), the predicted lift load over capacity, how many objects rest on it and
the seal margin.
"""

from __future__ import annotations

import sys

import numpy as np

from lerobot_uncgrasp.eval.run import _env_for, default_eval_env
from lerobot_uncgrasp.sim import oracle_action


def main() -> None:
    env = _env_for(default_eval_env(), None)
    for seed in (int(s) for s in sys.argv[1].split(",")):
        env.reset(seed=seed)
        done, attempt = False, 0
        while not done:
            action, chosen, candidates = oracle_action(env.unwrapped.scene, return_all=True)
            if not np.all(np.isfinite(action)):
                print(seed, "no candidate left", len(candidates))
                break
            _, _, terminated, truncated, info = env.step(action)
            attempt, done = attempt + 1, terminated or truncated
            if not info.get("grasp_success"):
                seal = "sealed" if chosen.seal.sealed else chosen.seal.reason
                print(seed, attempt, chosen.object_name, info.get("object_class"), "hold" if chosen.predicted_hold else "no hold",
                      seal, f"load {chosen.load:.2f} resting {chosen.resting_on_it} margin {chosen.seal_margin:.2f}")


if __name__ == "__main__":
    main()
