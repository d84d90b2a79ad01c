"""Record a checkpoint's greedy grasps on scenes: the maps each was decided on, the executed pixel and tilt, the
object class under it, and the outcome. `score.py` then asks any critic what it predicts for those grasps.

    .venv/bin/python docs/results/critic_transfer/record.py CHECKPOINT OUT.npz SEEDS

The checkpoint acts as it is evaluated (docs/results/twin/run_scenes.py): the shipped greedy rules
(`min_grasp_q` 0.1, `retry_area_radius` 0.045) and the pick centring it carries.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pick_centring"))
from probe import CentringProbe  # noqa: E402  (the shipped greedy rules, the rows completed by the outcome)

from lerobot_uncgrasp.eval.run import default_eval_env, run_episodes  # noqa: E402


class RecordingGrasper(CentringProbe):
    """A checkpoint with the shipped greedy rules and its own centring; one row per grasp sent, with its maps."""

    def __init__(self, path: str):
        super().__init__(path, radius=None)

    def act(self, env):
        action = super().act(env)
        if action is not None:
            maps, scene = env.unwrapped.last_maps, env.unwrapped.scene
            self.rows.append({"color": np.array(maps.color), "height": np.array(maps.height, dtype=np.float32),
                              "mask": np.array(maps.mask, dtype=bool),
                              "pixel": self.policy.last_selection["pixel"][0].numpy().astype(np.int64),
                              "tilt": np.asarray(action[3:5], dtype=np.float32),
                              "object_class": str(scene.object_class_of(scene.target_object(action)))})
        return action

    def outcome(self, scene_seed: int, info: dict) -> None:
        if self.rows and "held" not in self.rows[-1]:
            self.rows[-1]["refused"] = bool(info.get("refused", False))
        super().outcome(scene_seed, info)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("out", type=Path)
    p.add_argument("seeds")
    args = p.parse_args()
    grasper = RecordingGrasper(args.checkpoint)
    run_episodes(grasper, default_eval_env(), [int(s) for s in args.seeds.split(",")], progress=False)
    rows = [r for r in grasper.rows if "held" in r and not r["refused"]]
    for row in rows:
        row["success"] = row.pop("held")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **{k: np.stack([r[k] for r in rows]) for k in rows[0]}, checkpoint=args.checkpoint)
    print(f"{len(rows)} grasps, {100 * np.mean([r['success'] for r in rows]):.1f} % held -> {args.out}")


if __name__ == "__main__":
    main()
