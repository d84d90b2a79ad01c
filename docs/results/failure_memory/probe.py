"""What the retry memory sees of each failure (docs/results/failure_memory): per attempt, the twin's verdict and
how the heights in the cup's disc around the pick changed by the next decision.

    MUJOCO_GL=egl python docs/results/failure_memory/probe.py CKPT OUT.jsonl 920001,920002,...
    python docs/results/failure_memory/probe.py --table OUT.jsonl    # the report's table from it

One JSON line per attempt that has a next decision in its episode: scene_seed, attempt, pixel, success, verdict,
counted (the memory excluded the disc: no height in it moved by retry_min_height_change), max_change [m] (the largest
height change in the disc), pick_drop [m] (the height at the pick, before minus after) and mean_drop [m] (the mean of
before minus after over the disc's cells seen both times).
"""

import argparse
import json

import torch

from lerobot_uncgrasp.constants import OBS_HEIGHT, OBS_MASK
from lerobot_uncgrasp.eval.metrics import failure_verdict
from lerobot_uncgrasp.eval.run import PolicyGrasper, default_eval_env, run_episodes


class ProbingGrasper(PolicyGrasper):
    def __init__(self, path, out):
        super().__init__(path)
        self.out, self.pending, self.attempt = out, None, 0

    def new_episode(self):
        super().new_episode()
        self.pending, self.attempt = None, 0

    def act(self, env):
        batch = self.observation(env)
        height, mask = batch[OBS_HEIGHT][:, 0], batch[OBS_MASK][:, 0] > 0.5
        if self.pending is not None:
            row = self.pending
            pixel, before, seen_before = self.policy._last_pick
            disc = self.policy._pick_discs(pixel, *height.shape[1:])[0] & mask[0] & seen_before[0]
            diff = (before[0] - height[0])[disc]
            r, c = row["pixel"]
            row.update(max_change=float(diff.abs().max()) if disc.any() else None,
                       mean_drop=float(diff.mean()) if disc.any() else None,
                       pick_drop=float(before[0, r, c] - height[0, r, c]) if mask[0, r, c] else None)
            excluded_before = 0 if self.policy._excluded_regions is None else int(self.policy._excluded_regions.sum())
        action = super().act(env)
        if self.pending is not None:
            excluded_now = 0 if self.policy._excluded_regions is None else int(self.policy._excluded_regions.sum())
            self.pending["counted"] = excluded_now > excluded_before
            self.out.write(json.dumps(self.pending) + "\n")
            self.out.flush()
            self.pending = None
        return action

    def outcome(self, scene_seed, info):
        super().outcome(scene_seed, info)
        success = bool(info.get("grasp_success", False))
        self.pending = {"scene_seed": int(scene_seed), "attempt": self.attempt, "success": success,
                        "pixel": self.policy.last_selection["pixel"][0].tolist(),
                        "class": str(info.get("object_class", "")),
                        "verdict": failure_verdict(success, info.get("failure_reason")) if not info.get("refused") else "refused"}
        self.attempt += 1


def table(path: str, drop: float = 0.02) -> None:
    """Per verdict: the failures, those the "nothing moved" rule saw, those a mean drop under `drop` [m] sees."""
    rows = [json.loads(line) for line in open(path)]
    counts = {}
    for r in rows:
        c = counts.setdefault(r["verdict"], [0, 0, 0])
        c[0] += 1
        c[1] += int(r["counted"])
        c[2] += int(r["mean_drop"] is not None and r["mean_drop"] < drop)
    print(f"| verdict | attempts | nothing moved (the memory saw it) | mean drop < {100 * drop:g} cm |")
    print("| --- | --- | --- | --- |")
    for verdict, (n, moved, dropped) in sorted(counts.items(), key=lambda kv: -kv[1][0]):
        print(f"| {verdict} | {n} | {moved} | {dropped} |")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", nargs="?")
    p.add_argument("out", nargs="?")
    p.add_argument("seeds", nargs="?")
    p.add_argument("--table", help="print the table of a probe's output instead")
    args = p.parse_args()
    if args.table:
        return table(args.table)
    torch.set_num_threads(1)
    with open(args.out, "w") as out:
        grasper = ProbingGrasper(args.checkpoint, out)
        run_episodes(grasper, default_eval_env(), [int(s) for s in args.seeds.split(",")])


if __name__ == "__main__":
    main()
