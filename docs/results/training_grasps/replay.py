"""What an online run's training grasps were aimed at: its replay executed again on the twin.

    .venv/bin/python docs/results/training_grasps/replay.py RUN_DIR OUT.json

An online run keeps every grasp in its replay (a LeRobot dataset under RUN_DIR/replay/actor_00): the bin's scene
seed, the executed action (x, y, z, alpha, beta), the outcome, Q and the uncertainty at the pixel. The twin is
deterministic, so resetting each bin to its seed and executing its grasps in order replays the run; the env then says
what each grasp was aimed at (`info["object_class"]`, "" for no object: the floor, a wall, empty space) and which
objects were still in the bin. Every replayed outcome is checked against the recorded one (`agree`). The run's
per-decision diagnostics (RUN_DIR/replay/diagnostics_actor_00.jsonl: the UCB bonus at the chosen pixel) are joined
by order. The env is the run's own, from its last checkpoint's online_config.json.
"""

from __future__ import annotations

import json
import os
import sys
from collections import Counter
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from tqdm import tqdm  # noqa: E402

from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig  # noqa: E402
from lerobot_uncgrasp.hub.transfer import ONLINE_CONFIG  # noqa: E402
from lerobot_uncgrasp.online.actor import make_grasp_env  # noqa: E402

COLUMNS = ["action", "next.reward", "scene.seed", "episode_index", "grasp.q", "grasp.uncertainty", "grasp.objects_remaining"]
# The fields that shape a bin and what the camera sees of it (the rest of an env config is LeRobot's bookkeeping).
SCENE_FIELDS = ("task", "mode", "num_objects", "max_num_objects", "max_attempts", "map_height", "map_width", "camera_width",
                "camera_height", "cell", "depth_sees_clear_objects")


def training_env(run: Path) -> UncGraspBinEnvConfig:
    """The env the run trained on, from its last checkpoint's online_config.json."""
    configs = sorted(run.glob(f"checkpoints/*/pretrained_model/{ONLINE_CONFIG}"))
    if not configs:
        sys.exit(f"{run} has no checkpoint with an {ONLINE_CONFIG}")
    env = json.loads(configs[-1].read_text())["env"]
    return UncGraspBinEnvConfig(**{k: env[k] for k in SCENE_FIELDS if k in env})


def scalar(value) -> float:
    return float(np.asarray(value).ravel()[0])


def main(run_dir: str, out: str) -> None:
    run = Path(run_dir)
    files = sorted((run / "replay" / "actor_00" / "data").glob("*/*.parquet"))
    if not files:
        sys.exit(f"{run} has no replay (replay/actor_00/data/*/*.parquet)")
    grasps = pd.concat([pd.read_parquet(f, columns=COLUMNS) for f in files], ignore_index=True)
    diagnostics_file = run / "replay" / "diagnostics_actor_00.jsonl"
    diagnostics = [json.loads(line) for line in diagnostics_file.read_text().splitlines()] if diagnostics_file.is_file() else []
    env = make_grasp_env(training_env(run))
    scene = env.unwrapped.scene
    rows, bin_key, agree = [], None, 0
    try:
        for i, g in enumerate(tqdm(grasps.itertuples(index=False), total=len(grasps), desc=run.name)):
            seed, episode = int(scalar(g[2])), int(scalar(g[3]))
            if (seed, episode) != bin_key:
                env.reset(seed=seed)
                bin_key, attempt = (seed, episode), 0
            left = Counter(s.object_class for s, removed in zip(scene.specs, scene.removed, strict=True) if not removed)
            _, reward, *_, info = env.step(np.asarray(g[0], dtype=np.float32).ravel())
            held = scalar(g[1])
            agree += int(float(reward) == held)
            d = diagnostics[i] if i < len(diagnostics) else {}
            rows.append({"seed": seed, "attempt": attempt, "class": str(info.get("object_class") or "none"), "held": held,
                         "replayed": float(reward), "q": scalar(g[4]), "uncertainty": scalar(g[5]),
                         "bonus": float(d.get("bonus_chosen", float("nan"))), "left": dict(left)})
            attempt += 1
    finally:
        env.close()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps({"run": str(run), "grasps": len(rows), "agree": agree, "rows": rows}))
    print(f"{run}: {len(rows)} grasps replayed, {agree} with the recorded outcome")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
