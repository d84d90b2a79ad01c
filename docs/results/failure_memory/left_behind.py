"""Why objects stay in the bin (docs/results/failure_memory): at every greedy decision, each object still in the bin
as the policy sees it.

    MUJOCO_GL=egl python docs/results/failure_memory/left_behind.py CKPT OUT.jsonl 910001,910002,...
    MUJOCO_GL=egl python docs/results/failure_memory/left_behind.py scan 910001,910002,...   # the objects alone

One JSON line per decision: scene_seed, decision, no_grasp (the policy stopped), reason, and `objects`, one row per
object in the bin: class, top (the map cells where it is the topmost surface, by the twin's ground truth), seen (those
with valid depth: the only cells a grasp can aim at), q_seen (the critic's best Q there), q_open (the best Q there
outside the cells the retry memory excluded; null when none is left), sigma (the agents' mean spread there) and
true_depth (the share of its top cells whose height map lies within 5 mm of its true surface: a clear object that the
depth camera sees through reads the floor under it).
"""

import argparse
import json

import numpy as np
import torch

from lerobot_uncgrasp.constants import OBS_MASK
from lerobot_uncgrasp.eval.run import PolicyGrasper, default_eval_env, run_episodes
from lerobot_uncgrasp.sim.oracle import _surface

SEEN_THROUGH = 0.5  # a clear object with less than half its seen top cells within 5 mm of its true surface


class LeftBehindGrasper(PolicyGrasper):
    def __init__(self, path, out):
        super().__init__(path)
        self.out, self.decision, self.scene_seed = out, 0, None

    def new_episode(self):
        super().new_episode()
        self.decision = 0

    def act(self, env):
        action = super().act(env)
        H, W = self.map_shape
        batch = self.observation(env)
        seen = (batch[OBS_MASK][0, 0] > 0.5).numpy()
        maps = self.policy.last_maps
        q, sigma = maps["q"][0].numpy(), maps["v_epistemic"][0].clamp_min(0).sqrt().numpy()
        excluded = self.policy._excluded_mask(1, H, W, "cpu")[0].numpy()
        sel = self.policy.last_selection
        rows = []
        for row, top in objects_in_view(env, (H, W), seen):
            vis, open_ = top & seen, top & seen & ~excluded
            rows.append({**row, "q_seen": float(q[vis].max()) if vis.any() else None,
                         "q_open": float(q[open_].max()) if open_.any() else None,
                         "sigma": float(sigma[vis].mean()) if vis.any() else None})
        self.out.write(json.dumps({"scene_seed": self.scene_seed,
                                   "decision": self.decision, "no_grasp": bool(sel["no_grasp"][0]),
                                   "reason": sel["reason"][0], "objects": rows}) + "\n")
        self.out.flush()
        self.decision += 1
        return action


def objects_in_view(env, shape: tuple[int, int], seen: np.ndarray):
    """For each object in the bin: ({class, top, seen, true_depth}, its top cells (H, W) bool), from the twin's
    ground truth (a ray grid at the map's cells) against the env's height map."""
    scene = env.unwrapped.scene
    H, W = shape
    grid = scene.grid.resized(H, W)
    points, body = _surface(scene, grid.cell_size)
    body = body.T[::-1][:H, :W]  # (x, y) rays -> (row from y_max, col from x_min)
    true_height = scene.frame.to_base(points.reshape(-1, 3))[:, 2].reshape(points.shape[:2]).T[::-1][:H, :W] - grid.floor_z
    measured = env.unwrapped.last_maps.height
    for state in scene.object_states():
        top = body == state.body_id
        vis = top & seen
        true_depth = float(np.mean(np.abs(measured[vis] - true_height[vis]) < 0.005)) if vis.any() else 0.0
        yield {"class": state.spec.object_class, "top": int(top.sum()), "seen": int(vis.sum()),
               "true_depth": true_depth}, top


def scan(seeds: list[int]) -> None:
    """Per scene's first view: the objects, and those the depth camera sees through; no policy."""
    from lerobot_uncgrasp.online.actor import make_grasp_env

    env = make_grasp_env(default_eval_env())
    total = through = 0
    for seed in seeds:
        env.reset(seed=seed)
        rows = [row for row, _ in objects_in_view(env, env.unwrapped.last_maps.mask.shape, env.unwrapped.last_maps.mask)]
        total += len(rows)
        through += sum(r["class"] == "transparent" and r["true_depth"] < SEEN_THROUGH for r in rows)
    print(f"{len(seeds)} scenes: {total} objects, {through} of them clear objects the depth camera sees through "
          f"({100 * through / total:.1f} %): clearing without them at most {100 * (total - through) / total:.1f} %")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", help="a checkpoint, or 'scan' for the first views' objects alone (seeds then follow)")
    p.add_argument("out", nargs="?")
    p.add_argument("seeds", nargs="?")
    args = p.parse_args()
    torch.set_num_threads(1)
    if args.checkpoint == "scan":
        return scan([int(s) for s in (args.seeds or args.out).split(",")])
    with open(args.out, "w") as out:
        grasper = LeftBehindGrasper(args.checkpoint, out)
        for seed in (int(s) for s in args.seeds.split(",")):
            grasper.scene_seed = seed
            run_episodes(grasper, default_eval_env(), [seed], progress=False)


if __name__ == "__main__":
    main()
