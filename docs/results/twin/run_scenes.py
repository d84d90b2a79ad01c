"""`uncgrasp-eval`'s protocol one scene at a time, for docs/results/twin/report.md on a busy machine.

    MUJOCO_GL=egl .venv/bin/python docs/results/twin/run_scenes.py oracle outputs/twin/oracle 910001,910002
    MUJOCO_GL=egl .venv/bin/python docs/results/twin/run_scenes.py oracle outputs/twin/oracle 910001,910002 --finalize
    # a checkpoint, and the two hybrids that separate where it grasps from how it tilts the cup:
    .venv/bin/python docs/results/twin/run_scenes.py pretrained/offline-mv-n3-48x64 OUT --map 48 64
    .venv/bin/python docs/results/twin/run_scenes.py policy-pixel+labels-tilt=pretrained/offline-mv-n3-48x64 OUT --map 48 64
    .venv/bin/python docs/results/twin/run_scenes.py labels-pixel+policy-tilt=pretrained/offline-mv-n3-48x64 OUT --map 48 64
    # the labels, but a random cell among those they rate at least 0.95 of their best:
    .venv/bin/python docs/results/twin/run_scenes.py labels-near=0.95 OUT
    # the labels with LabelConfig fields (here the rim seal check):
    .venv/bin/python docs/results/twin/run_scenes.py labels-with='{"rim_max_drop": 0.013}' OUT
    # the checkpoint, never repeating a grasp at a pixel where one failed in the episode:
    .venv/bin/python docs/results/twin/run_scenes.py no-repeat=pretrained/offline-mv-n3-48x64 OUT --map 48 64
    # ... nor within a cup radius of one, and the labels likewise:
    .venv/bin/python docs/results/twin/run_scenes.py no-repeat-disc=pretrained/offline-mv-n3-96x128-mixed OUT
    .venv/bin/python docs/results/twin/run_scenes.py labels-no-repeat-disc OUT
    # the checkpoint on maps whose color is flattened to its mean per channel (geometry and validity only):
    .venv/bin/python docs/results/twin/run_scenes.py color-blind=pretrained/offline-mv-n3-96x128-mixed OUT

Runs `eval.run.run_episodes` with `default_eval_env()` (17 hard objects, 25 attempts, 640x480,
96x128) and `make_grasper(method)` on each seed (default 910001-910020) that has no saved episode
yet, pickling each `EpisodeResult` under OUT/episodes/ as it finishes, so a run cut short keeps its
scenes; then (or with --finalize only) writes metrics.json, episodes.csv and the plots from the
saved episodes of the given seeds with `eval.metrics.aggregate`, as `uncgrasp-eval` does.
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path

import numpy as np
import torch

from lerobot_uncgrasp.datasets.labels import LabelConfig
from lerobot_uncgrasp.eval.metrics import aggregate, saved_episodes, write_episodes_csv
from lerobot_uncgrasp.eval.plots import plot_episode_outcomes, plot_per_class
from lerobot_uncgrasp.eval.run import (
    LabelsGrasper,
    OracleGrasper,
    PolicyGrasper,
    default_eval_env,
    make_grasper,
    run_episodes,
)
from lerobot_uncgrasp.reproducibility import software_environment

HYBRIDS = ("policy-pixel+labels-tilt", "labels-pixel+policy-tilt")


class NoRepeatGrasper(PolicyGrasper):
    """A checkpoint that, within an episode, never sends a grasp to a pixel where one already failed
    (as it does for refused grasps): how much of a score is lost to repeating a failure on an unchanged scene."""

    def outcome(self, scene_seed: int, info: dict) -> None:
        super().outcome(scene_seed, info)
        if not info.get("grasp_success", False):
            self.policy.exclude_pixel(self.policy.last_selection["pixel"][0])


def cup_disc(center: tuple[int, int], shape: tuple[int, int], radius_cells: float) -> np.ndarray:
    """(H, W) bool: the cells within `radius_cells` of `center` (row, col)."""
    rows, cols = np.ogrid[:shape[0], :shape[1]]
    return (rows - center[0]) ** 2 + (cols - center[1]) ** 2 <= radius_cells**2


EXCLUSION_SCALE = 1.0  # the no-repeat discs' radius in cup radii (--exclusion_scale)
CENTRING_RADIUS = 0.022  # [m]: 7 cells of the 96x128 grid, the radius docs/results/block_geometry measured centring with


def cup_radius_cells(env) -> float:
    return EXCLUSION_SCALE * 0.5 * LabelConfig().cup_diameter / env.unwrapped.scene.grid.cell_size


class NoRepeatDiscGrasper(PolicyGrasper):
    """A checkpoint that, within an episode, never sends a grasp within a cup radius of one that failed:
    how much of a score is lost to a greedy policy retrying a failed spot a push did not change."""

    def act(self, env):
        self._radius, self._shape = cup_radius_cells(env), env.unwrapped.last_maps.mask.shape
        return super().act(env)

    def outcome(self, scene_seed: int, info: dict) -> None:
        super().outcome(scene_seed, info)
        if not info.get("grasp_success", False):
            r, c = (int(v) for v in self.policy.last_selection["pixel"][0].tolist())
            for rr, cc in zip(*np.nonzero(cup_disc((r, c), self._shape, self._radius)), strict=True):
                self.policy.exclude_pixel((int(rr), int(cc)))


class LabelsNoRepeatDiscGrasper(LabelsGrasper):
    """The heuristic labels under the same rule as `NoRepeatDiscGrasper`."""

    def new_episode(self) -> None:
        self.excluded, self.last_pixel = None, None

    def act(self, env):
        from lerobot_uncgrasp.datasets.labels import best_label_grasp

        labels = self.labels(env)
        if self.excluded is not None:
            labels.q = np.where(self.excluded, 0.0, labels.q).astype(np.float32)
        if labels.q.max() <= 0:
            return None
        action, self.last_pixel = best_label_grasp(labels, env.unwrapped.last_maps, env.unwrapped.scene.grid)
        self._radius, self._shape = cup_radius_cells(env), labels.q.shape
        return action

    def outcome(self, scene_seed: int, info: dict) -> None:
        if not info.get("grasp_success", False) and self.last_pixel is not None:
            disc = cup_disc(self.last_pixel, self._shape, self._radius)
            self.excluded = disc if self.excluded is None else self.excluded | disc


class LabelsNearBestGrasper(LabelsGrasper):
    """The heuristic labels with a learned critic's imprecision: a uniformly random cell among those the labels
    rate at least `fraction` of their best, with the labels' tilt there. How much success hangs on picking the
    labels' very best cell rather than one of its near-equals (a fitted critic's argmax lands on one)."""

    def __init__(self, fraction: float, seed: int = 0):
        super().__init__()
        self.fraction, self.rng = fraction, np.random.default_rng(seed)

    def act(self, env):
        labels, grid = self.labels(env), env.unwrapped.scene.grid
        if labels.q.max() <= 0:
            return None
        rows, cols = np.nonzero(labels.q >= self.fraction * labels.q.max())
        i = int(self.rng.integers(len(rows)))
        r, c = int(rows[i]), int(cols[i])
        x, y = grid.pixel_to_xy(r, c)
        z = grid.floor_z + float(env.unwrapped.last_maps.height[r, c])
        return np.array([x, y, z, *labels.action[:, r, c]], dtype=np.float32)


class MassBlindOracleGrasper(OracleGrasper):
    """The oracle without what no camera sees: it plans every grasp as if each object's density were uniform (its
    centre of mass at the volume-weighted centre of its collision geoms), so it cannot tell an L or T block's heavy
    head from its light handle, and learns nothing from a tear-off. Its score bounds what a policy that sees only
    the geometry can reach on the twin's bins (docs/results/failure_memory)."""

    def act(self, env):
        import dataclasses

        scene = env.unwrapped.scene
        true_states = scene.object_states

        def uniform_density_states(*args, **kwargs):
            states = true_states(*args, **kwargs)
            m, d = scene.model, scene.data
            for i, state in enumerate(states):
                geoms = np.flatnonzero((m.geom_bodyid == state.body_id) & (m.geom_contype > 0))
                if state.spec.heavy_ratio != 1.0 and geoms.size:
                    volume = np.prod(m.geom_size[geoms], axis=1)  # the blocks' boxes: half-sizes
                    centre = (d.geom_xpos[geoms] * volume[:, None]).sum(axis=0) / volume.sum()
                    states[i] = dataclasses.replace(state, com=scene.frame.to_base(centre))
            return states

        scene.object_states = uniform_density_states
        try:
            return super().act(env)
        finally:
            del scene.object_states  # the class's method again


class HybridGrasper(PolicyGrasper):
    """One half of the grasp from the checkpoint, the other from the heuristic labels on the same maps:
    `policy-pixel+labels-tilt` keeps the policy's pixel and takes the labels' (alpha, beta) there;
    `labels-pixel+policy-tilt` keeps the labels' best pixel and takes the policy's A_mu there."""

    def __init__(self, kind: str, path: str):
        super().__init__(path)
        self.kind = kind

    def act(self, env):
        from lerobot_uncgrasp.datasets.labels import best_label_grasp

        labels, maps, grid = LabelsGrasper().labels(env), env.unwrapped.last_maps, env.unwrapped.scene.grid
        if self.kind == "policy-pixel+labels-tilt":
            action = super().act(env)
            if action is None:
                return None
            r, c = (int(v) for v in self.policy.last_selection["pixel"][0].tolist())
            action[3:5] = labels.action[:, r, c]
            return action
        if labels.q.max() <= 0:
            return None
        action, (r, c) = best_label_grasp(labels, maps, grid)
        batch = self.observation(env)
        with torch.no_grad():
            tilt = self.policy.predict_maps(batch)["action_map"][0, :, r, c]
        action[3:5] = tilt.cpu().numpy()
        return action

    def refused(self):
        pass  # the labels half has no memory of refusals; the labels policy has none either


class RimCheckedGrasper(PolicyGrasper):
    """The checkpoint, its greedy pick kept off the cells where the labels' rim check (`labels.rim_geometry` on the
    same maps: a rim point more than 13 mm below the highest, or the rim more than 4 mm off a plane) says the cup
    cannot seal: the learned policies' block picks miss a seal twice as often as the labels'
    (docs/results/block_geometry). A measurement: the cells join the policy's per-episode exclusions for one decision."""

    def __init__(self, path: str, known_only: bool = False):
        super().__init__(path)
        self.known_only = known_only

    def act(self, env):
        from lerobot_uncgrasp.datasets.labels import rim_geometry

        maps = env.unwrapped.last_maps
        height = torch.from_numpy(np.ascontiguousarray(maps.height, dtype=np.float32))[None, None]
        valid = torch.from_numpy(maps.mask.astype(np.float32))[None, None]
        drop, planarity = rim_geometry(height, valid, 0.015 / env.unwrapped.scene.grid.cell_size, 16)
        bad = ((drop > 0.013) | (planarity > 0.004))[0, 0] & (valid[0, 0] > 0.5)
        if self.known_only:  # a rim point without depth (a clear object's edge) decides nothing
            bad &= torch.isfinite(drop[0, 0])
        kept = {b: set(cells) for b, cells in self.policy._excluded.items()}
        self.policy._excluded.setdefault(0, set()).update(map(tuple, torch.nonzero(bad).tolist()))
        try:
            return super().act(env)
        finally:
            self.policy._excluded = kept


class LabelsCentredGrasper(LabelsGrasper):
    """The heuristic labels' best grasp moved to the middle of its surface as the policy's `pick_centring_radius`
    moves a greedy pick (`perception.surface_centred_pixels`, CENTRING_RADIUS, 8 mm steps), the labels' tilt read at
    the moved cell: the reference for a policy evaluated with the centring."""

    def act(self, env):
        from lerobot_uncgrasp.perception import surface_centred_pixels

        labels = self.labels(env)
        if labels.q.max() <= 0:
            return None
        maps, grid = env.unwrapped.last_maps, env.unwrapped.scene.grid
        pick = torch.tensor([np.unravel_index(int(np.argmax(labels.q)), labels.q.shape)])
        allowed = torch.from_numpy(maps.mask & (labels.q > 0))[None]
        r, c = surface_centred_pixels(torch.from_numpy(maps.height.astype(np.float32))[None], allowed, pick,
                                      CENTRING_RADIUS / grid.cell_size, 0.008)[0].tolist()
        x, y = grid.pixel_to_xy(r, c)
        alpha, beta = labels.action[:, r, c]
        return np.array([x, y, grid.floor_z + float(maps.height[r, c]), alpha, beta], dtype=np.float32)


class ColorBlindGrasper(PolicyGrasper):
    """The checkpoint on maps whose color is flattened to its mean per channel: what the policy grasps from geometry
    and validity alone (which cue lets it grasp the clear objects whose depth reads the floor)."""

    def observation(self, env):
        from lerobot_uncgrasp.constants import OBS_COLOR

        batch = super().observation(env)
        color = batch[OBS_COLOR]
        batch[OBS_COLOR] = color.mean(dim=(-2, -1), keepdim=True).expand_as(color).clone()
        return batch


def refuse_a_learning_time_retry_setting(config, overrides: dict, method: str) -> None:
    """A run that learned with `--policy_override retry_exclusion_radius=0.0` keeps 0 in its checkpoint, and
    evaluating it as saved silently drops the retry memory every other evaluation has (sac s2 and s3 of
    docs/results/online_protocol, sessions 11-13). Say which memory the evaluation should use."""
    from lerobot_uncgrasp.policy import UncGraspConfig

    default = UncGraspConfig.__dataclass_fields__["retry_exclusion_radius"].default
    if config.retry_exclusion_radius != default and "retry_exclusion_radius" not in overrides:
        raise SystemExit(f"{method} keeps retry_exclusion_radius = {config.retry_exclusion_radius:g} from its training, "
                         f"the default is {default:g}: pass --policy_overrides '{{\"retry_exclusion_radius\": {default:g}}}' "
                         "to evaluate it as the others are, or the saved value to keep it")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("method", help="oracle | oracle-mass-blind | labels | random | a checkpoint | no-repeat=checkpoint | color-blind=checkpoint | HYBRID=checkpoint, "
                                  "HYBRID one of " + ", ".join(HYBRIDS))
    p.add_argument("out", type=Path)
    p.add_argument("seeds", nargs="?", default=",".join(str(s) for s in range(910001, 910021)))
    p.add_argument("--finalize", action="store_true", help="only aggregate the saved episodes")
    p.add_argument("--map", nargs=2, type=int, metavar=("H", "W"), help="grid size (default: the env's)")
    p.add_argument("--exclusion_scale", type=float, default=1.0, help="no-repeat discs' radius in cup radii")
    p.add_argument("--policy_overrides", default="{}", help="UncGraspConfig fields as JSON, set on the loaded checkpoint "
                                                             "(e.g. '{\"retry_exclusion_radius\": 0.015}')")
    p.add_argument("--clear_depth", action="store_true",
                   help="an ablation of the camera: the D415 model sees clear objects as opaque ones "
                        "(--env.depth_sees_clear_objects=true)")
    p.add_argument("--repeat", type=int, default=0,
                   help="the evaluation repeat: each scene under camera noise drawn from sensor seed R (0: the scene's "
                        "own stream, as every single evaluation); one folder per repeat, pair them as scene means")
    p.add_argument("--lcb", type=float, default=0.0,
                   help="rank greedy picks by Q - K * the ensemble's std (pessimism): the policy's greedy_lcb_ratio")
    args = p.parse_args()
    global EXCLUSION_SCALE
    EXCLUSION_SCALE = args.exclusion_scale
    seeds = [int(s) for s in args.seeds.split(",")]
    env_cfg = default_eval_env()
    env_cfg.depth_sees_clear_objects = args.clear_depth
    if args.map:
        env_cfg.map_height, env_cfg.map_width = args.map
    saved = args.out / "episodes"
    saved.mkdir(parents=True, exist_ok=True)
    if not args.finalize:
        kind, _, path = args.method.partition("=")
        if kind == "no-repeat":
            grasper = NoRepeatGrasper(path)
        elif kind == "no-repeat-disc":
            grasper = NoRepeatDiscGrasper(path)
        elif kind == "labels-no-repeat-disc":
            grasper = LabelsNoRepeatDiscGrasper()
        elif kind == "labels-centred":  # labels-centred= (nothing after the =)
            grasper = LabelsCentredGrasper()
        elif kind == "labels-near":
            grasper = LabelsNearBestGrasper(float(path))
        elif kind == "labels-lever":  # the heuristic labels with LabelConfig.lever_scale = the given metres
            grasper = LabelsGrasper(LabelConfig(lever_scale=float(path)))
        elif kind == "labels-with":  # the heuristic labels with LabelConfig fields from JSON: labels-with={"rim_max_drop": 0.013}
            grasper = LabelsGrasper(LabelConfig(**json.loads(path)))
        elif kind in ("rim-checked", "rim-checked-known"):
            grasper = RimCheckedGrasper(path, known_only=kind == "rim-checked-known")
        elif kind == "centred":  # the checkpoint with the policy's pick centring (UncGraspConfig.pick_centring_radius)
            grasper = make_grasper(path, "cpu", 0)
        elif kind == "color-blind":
            grasper = ColorBlindGrasper(path)
        elif kind == "oracle-mass-blind":
            grasper = MassBlindOracleGrasper()
        elif kind in HYBRIDS:
            grasper = HybridGrasper(kind, path)
        else:
            grasper = make_grasper(args.method, "cpu", 0)
        if hasattr(grasper, "policy"):
            overrides = json.loads(args.policy_overrides)
            if args.lcb:
                overrides["greedy_lcb_ratio"] = args.lcb
            if kind == "centred":
                overrides.setdefault("pick_centring_radius", CENTRING_RADIUS)
            refuse_a_learning_time_retry_setting(grasper.policy.config, overrides, args.method)
            for name, value in overrides.items():
                setattr(grasper.policy.config, name, value)
        for seed in seeds:
            path = saved / f"{seed}.pkl"
            if path.exists():
                continue
            episode = run_episodes(grasper, env_cfg, [seed], 1, None, 0, args.method, progress=False,
                                   first_repeat=args.repeat)[0]
            path.write_bytes(pickle.dumps(episode))
            print(seed, episode.attempts, episode.successes, episode.objects_total, episode.objects_removed, flush=True)
    found = saved_episodes(args.out)
    episodes = [found[s] for s in seeds if s in found]
    metrics = {"method": args.method, "policy_path": args.method, "task": env_cfg.task, "num_objects": env_cfg.num_objects,
               "max_attempts": env_cfg.max_attempts, "scene_seeds": [e.scene_seed for e in episodes], "repeats": 1,
               "repeat": args.repeat,
               "environment": software_environment(), **aggregate(episodes)}
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    write_episodes_csv(args.out / "episodes.csv", episodes, {"method": args.method})
    plot_episode_outcomes(args.out / "episodes.png", [e.outcomes for e in episodes], title=args.method)
    if metrics.get("per_class"):
        plot_per_class(args.out / "per_class.png", {args.method: metrics["per_class"]})
    print(f"{len(episodes)} scenes: success {metrics['grasp_success_rate']:.3f}, clearing {metrics['clearing_rate']:.3f}")


if __name__ == "__main__":
    main()
