"""Grasp attempts per second of the twin with 17 objects, and where the time goes; optionally
against a baseline version of the package in the same run.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_sim.py [--attempts 20] [--modes floating arm]
        [--camera 640x480 320x240] [--object_set regular hard] [--baseline DIR]

Per attempt: `oracle` (choosing the grasp from ground truth: the oracle's own cost, not the twin's),
`grasp` (execute_grasp: physics and, in arm mode, the OSC control), `render` (the D415 frame incl.
the depth model) and `project` (the shared perception path). `twin/s` is the twin's rate (grasp +
render + project), `all/s` includes the oracle. `(phys)` estimates the part of `grasp` spent in
mj_step: the attempt's physics steps times a bare mj_step of the freshly settled 17-object scene,
timed in the same run (an upper estimate: the scene empties as it is cleared).

`--baseline DIR` runs the same measurement, interleaved row by row, with the package found in DIR
(e.g. the commit before a change: `mkdir -p /tmp/base && git archive <commit> lerobot_uncgrasp robots
| tar -x -C /tmp/base`) and prints the ratio new / baseline of the twin's rate. Both versions
draw their own scenes from the same seeds (an object set that changed draws other objects).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def bench(mode: str, width: int, height: int, attempts: int, object_set: str, seed: int = 0) -> dict:
    import mujoco
    from tqdm import tqdm

    from lerobot_uncgrasp.perception import project_to_grid
    from lerobot_uncgrasp.sim import BinScene, SceneConfig, oracle_action

    scene = BinScene(SceneConfig(mode=mode, object_set=object_set, camera_width=width, camera_height=height))
    t = {"reset": 0.0, "oracle": 0.0, "grasp": 0.0, "render": 0.0, "project": 0.0}
    n, successes, scenes = 0, 0, 0
    bar = tqdm(total=attempts, desc=f"{mode} {width}x{height} {object_set}", leave=False)
    while n < attempts:
        t0 = time.perf_counter()
        scene.reset(seed=seed + scenes, num_objects=17)
        t["reset"] += time.perf_counter() - t0
        scenes += 1
        if scenes == 1:  # in-run baseline: bare mj_step of the full 17-object scene (on a copy)
            m, d = scene.model, copy.copy(scene.data)
            t0 = time.perf_counter()
            for _ in range(300):
                mujoco.mj_step(m, d)
            step_s = (time.perf_counter() - t0) / 300
        steps_before = scene._driver.timing["physics_steps"]
        for _ in range(25):
            if n >= attempts or scene.objects_remaining == 0:
                break
            t0 = time.perf_counter()
            action = oracle_action(scene)
            t1 = time.perf_counter()
            outcome = scene.execute_grasp(action)
            t2 = time.perf_counter()
            color, depth = scene.render()
            t3 = time.perf_counter()
            project_to_grid(color, depth, scene.camera, scene.grid)
            t4 = time.perf_counter()
            t["oracle"] += t1 - t0
            t["grasp"] += t2 - t1
            t["render"] += t3 - t2
            t["project"] += t4 - t3
            n += 1
            successes += outcome.success
            bar.update(1)
        t["physics_steps"] = t.get("physics_steps", 0) + scene._driver.timing["physics_steps"] - steps_before
    bar.close()
    per = {key: v / n for key, v in t.items() if key not in ("reset", "physics_steps")}
    twin = per["grasp"] + per["render"] + per["project"]
    scene.close()
    return {
        "mode": mode, "camera": f"{width}x{height}", "object_set": object_set, "attempts": n, "success_rate": successes / n,
        "attempts_per_s": 1.0 / (twin + per["oracle"]), "twin_attempts_per_s": 1.0 / twin,
        "per_attempt_ms": {k: 1e3 * v for k, v in per.items()},
        "physics_steps_per_attempt": t["physics_steps"] / n, "mj_step_us": 1e6 * step_s,
        "physics_ms_est": 1e3 * step_s * t["physics_steps"] / n, "reset_s": t["reset"] / scenes,
    }


def _bench_in(tree: str, mode: str, cam: str, attempts: int, object_set: str) -> dict:
    """The same row measured in a subprocess that imports the package from `tree`."""
    env = {**os.environ, "PYTHONPATH": os.path.abspath(tree)}
    cmd = [sys.executable, os.path.abspath(__file__), "--one", json.dumps([mode, cam, attempts, object_set])]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True, cwd=os.path.abspath(tree)).stdout
    return json.loads(out.strip().splitlines()[-1])


def _print(rows: list[dict]) -> None:
    header = (f"{'version':9s} {'mode':9s} {'camera':8s} {'set':8s} {'twin/s':>6s} {'all/s':>6s} {'succ':>5s} {'oracle':>7s} "
              f"{'grasp':>7s} {'(phys)':>7s} {'render':>7s} {'project':>8s} {'steps':>6s} {'mj_step':>8s} {'reset':>6s}")
    print(header)
    for r in rows:
        pa = r["per_attempt_ms"]
        print(f"{r.get('version', 'this'):9s} {r['mode']:9s} {r['camera']:8s} {r['object_set']:8s} {r['twin_attempts_per_s']:6.2f} "
              f"{r['attempts_per_s']:6.2f} {r['success_rate']:5.2f} {pa['oracle']:6.1f}m {pa['grasp']:6.1f}m "
              f"{r['physics_ms_est']:6.1f}m {pa['render']:6.1f}m {pa['project']:7.1f}m {r['physics_steps_per_attempt']:6.0f} "
              f"{r['mj_step_us']:6.0f}us {r['reset_s']:5.2f}s")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--attempts", type=int, default=20)
    p.add_argument("--modes", nargs="+", default=["floating", "arm"])
    p.add_argument("--camera", nargs="+", default=["640x480", "320x240"])
    p.add_argument("--object_set", nargs="+", default=["regular"])
    p.add_argument("--baseline", default=None, help="a folder holding the baseline's lerobot_uncgrasp/ (and robots/)")
    p.add_argument("--one", default=None, help=argparse.SUPPRESS)  # internal: one row as JSON
    args = p.parse_args()
    if args.one:
        mode, cam, attempts, object_set = json.loads(args.one)
        w, h = (int(v) for v in cam.split("x"))
        print(json.dumps(bench(mode, w, h, attempts, object_set)))
        return
    rows = []
    for object_set in args.object_set:
        for mode in args.modes:
            for cam in args.camera:
                if args.baseline:
                    rows.append({**_bench_in(args.baseline, mode, cam, args.attempts, object_set), "version": "baseline"})
                w, h = (int(v) for v in cam.split("x"))
                rows.append({**bench(mode, w, h, args.attempts, object_set), "version": "this"})
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    _print(rows)
    if args.baseline:
        print("twin attempts/s, this / baseline (same row):")
        for base, new in zip(rows[0::2], rows[1::2], strict=True):
            print(f"  {new['mode']:9s} {new['camera']:8s} {new['object_set']:8s} "
                  f"{new['twin_attempts_per_s'] / base['twin_attempts_per_s']:.2f}  "
                  f"(oracle {new['per_attempt_ms']['oracle']:.0f} ms vs {base['per_attempt_ms']['oracle']:.0f} ms)")
    print("goals: floating >= 3 attempts/s, arm >= 0.5 attempts/s (17 objects, 2 cores)")


if __name__ == "__main__":
    main()
