"""Import time of the plugin: `import lerobot_policy_uncgrasp` (what LeRobot's plugin discovery runs)
against a baseline in the same run, the LeRobot modules the plugin cannot do without.

    .venv/bin/python benchmarks/bench_import.py --repeats 5

    git archive <rev> lerobot_uncgrasp lerobot_policy_uncgrasp robots | tar -x -C /tmp/old
    .venv/bin/python benchmarks/bench_import.py --repeats 5 --tree /tmp/old    # and an older tree

Each import runs in a fresh interpreter; the runs alternate, so load from other processes hits
them alike. Reports the median CPU time (less sensitive to load than wall time, also given) of
each, the plugin's CPU time beyond the baseline, and whether MuJoCo or robosuite were imported.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

BASELINE = (
    "import gymnasium, lerobot.configs, lerobot.policies.pretrained, lerobot.envs.configs, "
    "lerobot.robots.config, lerobot.cameras.realsense, lerobot.processor"
)
PLUGIN = "import lerobot_policy_uncgrasp"
PROBE = (
    "import json, resource, sys, time; t = time.perf_counter(); c = time.process_time(); {stmt}; "
    "print(json.dumps({{'s': time.perf_counter() - t, 'cpu': time.process_time() - c, "
    "'sim': sorted({{m.split('.')[0] for m in sys.modules if m.split('.')[0] in ('mujoco', 'robosuite')}})}}))"
)


def timed(stmt: str, tree: str | None = None) -> dict:
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}
    if tree:  # an exported older tree (git archive REV | tar -x -C DIR) comes before the editable install
        env["PYTHONPATH"] = tree
    # From inside the tree, so that neither the working directory nor the editable install shadows it.
    cwd = tree or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(stmt=stmt)], capture_output=True, text=True, env=env, cwd=cwd, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--tree", action="append", default=[], help="also time the plugin from this exported tree")
    args = p.parse_args()
    runs = {"baseline (LeRobot modules)": (BASELINE, None), "plugin (this tree)": (PLUGIN, None)}
    runs.update({f"plugin ({tree})": (PLUGIN, tree) for tree in args.tree})
    for stmt, tree in runs.values():
        timed(stmt, tree)  # warm the file cache once for each
    results = {name: [] for name in runs}
    for _ in range(args.repeats):
        for name, (stmt, tree) in runs.items():
            results[name].append(timed(stmt, tree))
    base = results["baseline (LeRobot modules)"]
    for name, rs in results.items():
        cpu = statistics.median(r["cpu"] for r in rs)
        wall = statistics.median(r["s"] for r in rs)
        extra = statistics.median(r["cpu"] - b["cpu"] for r, b in zip(rs, base, strict=True))
        sim = sorted({m for r in rs for m in r["sim"]}) or "none"
        print(f"{name:40s} cpu median {cpu:6.2f} s  wall median {wall:6.2f} s  "
              f"cpu beyond baseline {extra:+6.2f} s  cpu ratio {cpu / statistics.median(b['cpu'] for b in base):.2f}  "
              f"simulator imported: {sim}")


if __name__ == "__main__":
    main()
