"""Which height-map feature tells where on an irregular block a lift would hold? (docs/results/block_geometry)

    MUJOCO_GL=egl python docs/results/block_geometry/scan.py OUT.npz 920001,920002,... [--after 0,4,8]
    python docs/results/block_geometry/scan.py --table OUT.npz [OUT2.npz ...]
    MUJOCO_GL=egl python docs/results/block_geometry/scan.py OUT.jsonl 920001,... --calibrate labels|CHECKPOINT
    python docs/results/block_geometry/scan.py --calibration_table OUT.jsonl
    python docs/results/block_geometry/scan.py --categories OUT.jsonl [OUT2.jsonl ...] [--plot OUT.png]

Why do block grasps fail? `--calibrate` runs a grasper (the labels, or a checkpoint with the shipped rules) through
the scenes and logs at each pick the twin's static prediction (`PredictionLogger`) beside the outcome;
`--calibration_table` / `--categories` sort the block attempts by it.

For each scene (after the oracle has taken `--after` objects out, so that the piles differ) every grid cell whose
label Q is above 0 and whose cup axis meets an irregular block is scored by the twin's own prediction (the oracle's:
`BinScene.predict_seal` with the cup along the labels' approach, then `suction.predicted_lift_load` with the block's
true mass and centre of mass): the seal forms on that block and the lift load stays under the capacity; `--table`
also asks that nothing rests on the block and the load stays under half the capacity (what the calibration found
to hold).
Beside it, the features a label could compute from the maps alone (`features`). `--table` ranks them: the AUC within
each block (0.5: no better than chance), and how often each feature's best cell on a block holds.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage

from lerobot_uncgrasp.cell.workspace import approach_from_angles
from lerobot_uncgrasp.constants import OBS_COLOR
from lerobot_uncgrasp.datasets.labels import LabelConfig, heuristic_labels, rim_geometry
from lerobot_uncgrasp.datasets.make_dataset import empty_bin_background
from lerobot_uncgrasp.eval.metrics import failure_verdict
from lerobot_uncgrasp.eval.run import LabelsGrasper, PolicyGrasper, default_eval_env, run_episodes
from lerobot_uncgrasp.online.actor import make_grasp_env
from lerobot_uncgrasp.perception import largest_neighbour_step
from lerobot_uncgrasp.sim.oracle import _resting_on, lift_acceleration, oracle_action
from lerobot_uncgrasp.sim.suction import predicted_lift_load

STEP = LabelConfig().surface_step  # [m]
RADII = (0.02, 0.035, 0.05, 0.065)  # windows of the local-centroid features [m]


def neighbour_step(maps: np.ndarray) -> np.ndarray:
    """(H, W): `perception.largest_neighbour_step` of maps (C, H, W) or (H, W)."""
    t = torch.from_numpy(np.asarray(maps, dtype=np.float64))
    return largest_neighbour_step(t.reshape(1, -1, *t.shape[-2:]))[0].numpy()


def flat_surface(height: np.ndarray, objects: np.ndarray, step: float = STEP) -> np.ndarray:
    """(H, W) bool: object cells with no 4-neighbour more than `step` higher or lower."""
    return objects & (neighbour_step(height) <= step)


def covered_share(height: np.ndarray, objects: np.ndarray, color: np.ndarray, ring: int = 2) -> np.ndarray:
    """(H, W): per cell, the share of the ring of cells around its surface (`ring` cells wide) that lie more than the
    labels' step above the surface's highest cell: something next to it, or lying on it. 1 off every surface.
    Surfaces as the lever labels make them (`surface_centre_distance`): heights and colours without a step."""
    H, W = height.shape
    flat = flat_surface(height, objects) & (neighbour_step(color) <= LabelConfig().surface_color_step)
    segments, count = ndimage.label(flat)
    out = np.ones((H, W))
    for k, sl in enumerate(ndimage.find_objects(segments), start=1):
        r0, r1 = max(0, sl[0].start - ring), min(H, sl[0].stop + ring)
        c0, c1 = max(0, sl[1].start - ring), min(W, sl[1].stop + ring)
        seg = segments[r0:r1, c0:c1] == k
        around = ndimage.binary_dilation(seg, iterations=ring) & ~seg
        if around.sum() == 0:
            continue
        top = height[r0:r1, c0:c1][seg].max()
        out[r0:r1, c0:c1][seg] = (height[r0:r1, c0:c1][around] > top + STEP).mean()
    return out


def features(height: np.ndarray, objects: np.ndarray, valid: np.ndarray, cell: float, cells: np.ndarray,
             color: np.ndarray) -> dict:
    """Per cell of `cells` (N, 2): edge distance [m] (to the nearest cell off the flat surface), and per window
    radius R the distance [m] from the cell to the centroid of the cells within R that are connected to it on the
    flat surface (`centroid_R`) and their share of the disc (`fill_R`)."""
    flat = flat_surface(height, objects)
    out = {"edge": ndimage.distance_transform_edt(flat)[cells[:, 0], cells[:, 1]] * cell}
    for R in RADII:
        r = int(math.ceil(R / cell))
        ax = np.arange(-r, r + 1)
        disc = ax[:, None] ** 2 + ax[None] ** 2 <= (R / cell) ** 2
        pad = np.pad(flat, r)
        cen, fill = np.zeros(len(cells)), np.zeros(len(cells))
        for n, (i, j) in enumerate(cells):
            win = pad[i:i + 2 * r + 1, j:j + 2 * r + 1] & disc
            if not win[r, r]:
                cen[n], fill[n] = math.inf, 0.0
                continue
            lab, _ = ndimage.label(win)
            mine = lab == lab[r, r]
            rr, cc = np.nonzero(mine)
            cen[n] = math.hypot(rr.mean() - r, cc.mean() - r) * cell
            fill[n] = mine.sum() / disc.sum()
        out[f"centroid_{int(R * 1000)}"], out[f"fill_{int(R * 1000)}"] = cen, fill
    for R in RADII:  # how far the surroundings rise above the cell: an object lying on the block pins it
        r = int(math.ceil(R / cell))
        ax = np.arange(-r, r + 1)
        disc = ax[:, None] ** 2 + ax[None] ** 2 <= (R / cell) ** 2
        top = ndimage.maximum_filter(np.where(valid, height, -np.inf), footprint=disc, mode="constant", cval=-np.inf)
        out[f"above_{int(R * 1000)}"] = (top - height)[cells[:, 0], cells[:, 1]]
    out["height"] = height[cells[:, 0], cells[:, 1]]
    out["covered"] = covered_share(height, objects, color)[cells[:, 0], cells[:, 1]]
    drop, planarity = rim_geometry(torch.from_numpy(height)[None, None], torch.from_numpy(valid.astype(np.float32))[None, None],
                                   0.015 / cell, 16)
    out["rim_planarity"] = planarity[0, 0].numpy()[cells[:, 0], cells[:, 1]]
    out["rim_drop"] = drop[0, 0].numpy()[cells[:, 0], cells[:, 1]]
    return out


def scan_scene(env, seed: int, after: list[int]) -> list[dict]:
    env.reset(seed=seed)
    scene = env.unwrapped.scene
    accel = lift_acceleration(scene)
    rows, taken = [], 0
    for stage in sorted(after):
        while taken < stage:  # the oracle empties the bin a little between scans
            action = oracle_action(scene)
            if not np.all(np.isfinite(action)):
                return rows
            env.step(action)
            taken += 1
        maps = env.unwrapped.last_maps
        grid = scene.grid
        labels = heuristic_labels(maps, grid.cell_size, empty_bin_background(scene), LabelConfig())
        states = {s.name: s for s in scene.object_states()}
        resting = _resting_on(scene, {s.body_id for s in states.values()})
        cells = np.argwhere(labels.q > 0)
        found = []  # (row, col) and the ground truth of each block cell
        for i, j in cells:
            x, y = grid.pixel_to_xy(i, j)
            a = np.array([x, y, grid.floor_z + maps.height[i, j], *labels.action[:, i, j]], dtype=np.float64)
            name = scene.target_object(a)
            if name is None or scene.object_class_of(name) != "irregular" or scene.check_action(a) is not None:
                continue
            state = states[name]
            loads = []
            for approach in (a, np.array([*a[:3], 0.0, 0.0])):  # the labels' tilt, and straight down
                seal = scene.predict_seal(approach)
                lr = math.inf
                if seal.sealed and seal.body_id == state.body_id:
                    axis = np.asarray(approach_from_angles(approach[3], approach[4]), dtype=np.float64)
                    lr = float(predicted_lift_load(scene.suction, state.mass, scene.frame.to_world(state.com),
                                                   seal.center, axis, accel))
                loads.append(lr)
            found.append(((i, j), {"scene": seed, "stage": stage, "row": int(i), "col": int(j), "object": name,
                                   "hold": loads[0] < 1.0, "hold_down": loads[1] < 1.0, "load": loads[0],
                                   "resting_on_it": resting[state.body_id],
                                   "com_distance": math.hypot(x - state.com[0], y - state.com[1]),
                                   "label_q": float(labels.q[i, j])}))
        if not found:
            continue
        keep = np.array([c for c, _ in found])
        color = maps.policy_arrays()[OBS_COLOR].astype(np.float64)  # (3, H, W), 0-255
        f = features(maps.height.astype(np.float64), labels.objects, maps.mask.astype(bool), grid.cell_size, keep, color)
        rows += [dict(row, **{k: float(v[n]) for k, v in f.items()}) for n, (_, row) in enumerate(found)]
    return rows


class PredictionLogger:
    """A grasper (the labels, or a checkpoint's `PolicyGrasper` with the shipped rules) that logs per attempt the
    twin's static prediction at its pick (the seal, the lift load, the objects resting on the target) beside the
    attempt's outcome: how far the prediction the scan scores cells by is from what the attempts do, and why a
    policy's block grasps fail."""

    def __init__(self, grasper, out: Path):
        self.grasper, self.out, self.pending = grasper, out, None
        self.map_shape = grasper.map_shape

    def new_episode(self) -> None:
        if hasattr(self.grasper, "new_episode"):
            self.grasper.new_episode()

    def refused(self) -> None:
        if hasattr(self.grasper, "refused"):
            self.grasper.refused()

    def act(self, env):
        action = self.grasper.act(env)
        if action is None:
            return None
        scene = env.unwrapped.scene
        name = scene.target_object(action)
        states = {s.name: s for s in scene.object_states()}
        self.pending = {"target_class": scene.object_class_of(name), "load": math.inf, "sealed": False,
                        "seal_reason": "", "resting_on_it": -1}
        if name is not None:
            state = states[name]
            seal = scene.predict_seal(action)
            self.pending.update(sealed=bool(seal.sealed and seal.body_id == state.body_id), seal_reason=seal.reason,
                                resting_on_it=_resting_on(scene, {s.body_id for s in states.values()})[state.body_id])
            if self.pending["sealed"]:
                a = np.asarray(action, dtype=np.float64)
                axis = np.asarray(approach_from_angles(a[3], a[4]), dtype=np.float64)
                self.pending["load"] = float(predicted_lift_load(scene.suction, state.mass, scene.frame.to_world(state.com),
                                                                 seal.center, axis, lift_acceleration(scene)))
        return action

    def outcome(self, scene_seed: int, info: dict) -> None:
        if hasattr(self.grasper, "outcome"):
            self.grasper.outcome(scene_seed, info)
        if self.pending is None:
            return
        success = bool(info.get("grasp_success", False))
        row = dict(self.pending, scene_seed=int(scene_seed), success=success, object_class=str(info.get("object_class", "")),
                   verdict=failure_verdict(success, info.get("failure_reason")))
        with self.out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        self.pending = None


CATEGORIES = {  # the twin's static prediction at a block pick
    "no seal on the target": lambda r: not r["sealed"],
    "sealed, over capacity": lambda r: r["sealed"] and r["load"] >= 1,
    "sealed, under capacity, something rests on it": lambda r: r["sealed"] and r["load"] < 1 and r["resting_on_it"] > 0,
    "sealed, free, load 0.5-1": lambda r: r["sealed"] and 0.5 <= r["load"] < 1 and r["resting_on_it"] == 0,
    "sealed, free, load < 0.5": lambda r: r["sealed"] and r["load"] < 0.5 and r["resting_on_it"] == 0,
}


def block_rows(path: str) -> list[dict]:
    rows = [json.loads(x) for x in Path(path).read_text().splitlines() if x.strip()]
    return [r for r in rows if r["target_class"] == "irregular"]


def category_table(paths: list[str]) -> str:
    """Per grasper: its block attempts by the twin's prediction at the pick, each category's share and hold rate."""
    lines = ["| grasper | block attempts | held [%] | " + " | ".join(f"{c}: share / held [%]" for c in CATEGORIES) + " |",
             "| --- | --- | --- | " + " | ".join("---" for _ in CATEGORIES) + " |"]
    for path in paths:
        rows = block_rows(path)
        cells = []
        for fn in CATEGORIES.values():
            sel = [r for r in rows if fn(r)]
            held = f"{100 * np.mean([r['success'] for r in sel]):.0f}" if sel else "-"
            cells.append(f"{100 * len(sel) / len(rows):.0f} / {held}")
        lines.append(f"| {Path(path).stem} | {len(rows)} | {100 * np.mean([r['success'] for r in rows]):.1f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_categories(paths: list[str], out: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    width = 0.8 / len(paths)
    for k, path in enumerate(paths):
        rows = block_rows(path)
        share = [100 * sum(fn(r) for r in rows) / len(rows) for fn in CATEGORIES.values()]
        held = [100 * np.mean([r["success"] for r in rows if fn(r)]) if any(fn(r) for r in rows) else 0
                for fn in CATEGORIES.values()]
        x = np.arange(len(CATEGORIES)) + k * width
        axes[0].bar(x, share, width, label=Path(path).stem)
        axes[1].bar(x, held, width, label=Path(path).stem)
    for ax, title in zip(axes, ("share of the block attempts [%]", "of those, held [%]"), strict=True):
        ax.set_xticks(np.arange(len(CATEGORIES)) + 0.4 - width / 2)
        ax.set_xticklabels([c.replace(", ", ",\n") for c in CATEGORIES], fontsize=7)
        ax.set_title(title)
    axes[0].legend(fontsize=8)
    fig.suptitle("Block attempts by the twin's prediction at the pick (20 validation scenes)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def calibration_table(path: str) -> str:
    rows = block_rows(path)
    lines = [f"{len(rows)} attempts on irregular blocks ({Path(path).stem})", "",
             "| the twin's prediction at the pick | attempts | held [%] | verdicts |", "| --- | --- | --- | --- |"]

    def line(name, sel):
        verdicts = {}
        for r in sel:
            verdicts[r["verdict"]] = verdicts.get(r["verdict"], 0) + 1
        top = ", ".join(f"{v} {k}" for k, v in sorted(verdicts.items(), key=lambda t: -t[1])[:3])
        held = 100 * np.mean([r["success"] for r in sel]) if sel else math.nan
        lines.append(f"| {name} | {len(sel)} | {held:.0f} | {top} |")

    line("no seal on the target", [r for r in rows if not r["sealed"]])
    for lo, hi in ((0, 0.5), (0.5, 0.8), (0.8, 1.0), (1.0, math.inf)):
        line(f"sealed, load {lo}-{hi}", [r for r in rows if r["sealed"] and lo <= r["load"] < hi])
    line("sealed, load < 1, something rests on it", [r for r in rows if r["sealed"] and r["load"] < 1 and r["resting_on_it"] > 0])
    line("sealed, load < 1, nothing rests on it", [r for r in rows if r["sealed"] and r["load"] < 1 and r["resting_on_it"] == 0])
    return "\n".join(lines)


def auc(scores: np.ndarray, positive: np.ndarray) -> float:
    pos, neg = scores[positive], scores[~positive]
    if len(pos) == 0 or len(neg) == 0:
        return math.nan
    return float((pos[:, None] > neg[None]).mean() + 0.5 * (pos[:, None] == neg[None]).mean())


# Each feature as a score (higher: a better cell).
SCORES = {
    "label Q (the paper's)": lambda d: d["label_q"],
    "ground truth: -distance to the centre of mass": lambda d: -d["com_distance"],
    "edge distance": lambda d: d["edge"],
    **{f"-centroid offset, R {r} mm": (lambda d, r=r: -d[f"centroid_{r}"]) for r in (20, 35, 50, 65)},
    **{f"fill, R {r} mm": (lambda d, r=r: d[f"fill_{r}"]) for r in (20, 35, 50, 65)},
    "-rim planarity": lambda d: -d["rim_planarity"],
    "height": lambda d: d["height"],
    **{f"-rise around, R {r} mm": (lambda d, r=r: -d[f"above_{r}"]) for r in (20, 35, 50, 65)},
    **{f"label Q x (rise around R {r} mm < 10 mm)": (lambda d, r=r: d["label_q"] * (d[f"above_{r}"] < 0.01)) for r in (35, 50, 65)},
    "-covered share of the surface's surroundings": lambda d: -d["covered"],
    **{f"label Q x (1 - {w} x covered)": (lambda d, w=w: d["label_q"] * (1 - w * d["covered"])) for w in (0.5, 1.0)},
    **{f"label Q + {k} x height [m]": (lambda d, k=k: d["label_q"] + k * d["height"]) for k in (2, 5, 10)},
    **{f"label Q x (edge distance > {e} mm)": (lambda d, e=e: d["label_q"] * (d["edge"] > e / 1000)) for e in (8, 12, 16)},
    **{f"label Q - rise around R {r} mm / 5 cm": (lambda d, r=r: d["label_q"] - d[f"above_{r}"] / 0.05) for r in (35, 50, 65)},
}


def table(paths: list[str]) -> str:
    d = {}
    for p in paths:
        z = np.load(p, allow_pickle=True)
        for k in z.files:
            d.setdefault(k, []).append(z[k])
    d = {k: np.concatenate(v) for k, v in d.items()}
    key = np.array([f"{s}/{t}/{o}" for s, t, o in zip(d["scene"], d["stage"], d["object"], strict=True)])
    blocks = np.unique(key)
    hold = d["hold"].astype(bool)
    if "covered" in d:  # does the surface feature tell a pinned block (something rests on it) from a free one?
        u = np.array([np.flatnonzero(key == b)[np.argmax(d["label_q"][key == b])] for b in blocks])
        pinned = d["resting_on_it"][u] > 0
        print(f"pinned blocks {pinned.mean():.2f}; AUC of the covered share for pinned: {auc(d['covered'][u], pinned):.2f} "
              f"(at the labels' best cell of each block)")
    if "resting_on_it" in d:  # the calibration (--calibration_table): attempts on pinned blocks tear off; 0.5 keeps a margin
        print(f"{100 * hold.mean():.1f} % sealed under capacity; free and under half of it: ", end="")
        hold = hold & (d["resting_on_it"] == 0) & (d["load"] < 0.5)
        print(f"{100 * hold.mean():.1f} %")
    lines = [f"{len(hold)} block cells on {len(blocks)} blocks (scene x stage), {100 * hold.mean():.1f} % predicted to hold; "
             f"{sum(hold[key == b].any() for b in blocks)} blocks with a holding cell",
             f"straight down: {100 * d['hold_down'].mean():.1f} % of the cells, either approach {100 * (hold | d['hold_down']).mean():.1f} %",
             "", "| score | AUC within a block (mean over blocks with both) | AUC over all block cells | its best cell per block holds [%] "
             "| its top decile per block holds [%] | its best block cell per scan holds [%] |",
             "| --- | --- | --- | --- | --- | --- |"]
    scans = np.array([f"{s}/{t}" for s, t in zip(d["scene"], d["stage"], strict=True)])
    for name, fn in SCORES.items():
        s = np.nan_to_num(fn(d).astype(np.float64), nan=-1e9, posinf=1e9, neginf=-1e9)
        within = [auc(s[key == b], hold[key == b]) for b in blocks]
        within = [a for a in within if not math.isnan(a)]
        best = [hold[key == b][np.argmax(s[key == b])] for b in blocks]
        decile = [hold[key == b][s[key == b] >= np.quantile(s[key == b], 0.9)].mean() for b in blocks]
        per_scan = [hold[scans == c][np.argmax(s[scans == c])] for c in np.unique(scans)]
        lines.append(f"| {name} | {np.mean(within):.2f} ({len(within)}) | {auc(s, hold):.2f} | {100 * np.mean(best):.0f} "
                     f"| {100 * np.mean(decile):.0f} | {100 * np.mean(per_scan):.0f} ({len(per_scan)}) |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("out", nargs="?")
    p.add_argument("seeds", nargs="?")
    p.add_argument("--after", default="0,4,8", help="scan after the oracle has taken this many objects out")
    p.add_argument("--table", nargs="+")
    p.add_argument("--calibrate", help="'labels' or a checkpoint: its attempts (OUT.jsonl) with the prediction at each")
    p.add_argument("--policy_overrides", default='{"min_grasp_q": 0.1, "retry_area_radius": 0.045}')
    p.add_argument("--calibration_table")
    p.add_argument("--categories", nargs="+", help="calibration rows: the block attempts by prediction, per grasper")
    p.add_argument("--plot", help="with --categories: the same as a PNG")
    a = p.parse_args()
    if a.table:
        print(table(a.table))
        return
    if a.categories:
        print(category_table(a.categories))
        if a.plot:
            plot_categories(a.categories, a.plot)
        return
    if a.calibration_table:
        print(calibration_table(a.calibration_table))
        return
    if a.calibrate:
        out = Path(a.out)
        out.unlink(missing_ok=True)
        if a.calibrate == "labels":
            grasper = LabelsGrasper()
        else:
            grasper = PolicyGrasper(a.calibrate)
            for k, v in json.loads(a.policy_overrides).items():
                setattr(grasper.policy.config, k, v)
        run_episodes(PredictionLogger(grasper, out), default_eval_env(), [int(x) for x in a.seeds.split(",")],
                     label=Path(a.calibrate).name)
        return
    env = make_grasp_env(default_eval_env())
    rows = []
    for s in a.seeds.split(","):
        rows += scan_scene(env, int(s), [int(x) for x in a.after.split(",")])
        print(s, len(rows), flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, **{k: np.array([r[k] for r in rows]) for k in rows[0]})


if __name__ == "__main__":
    main()
