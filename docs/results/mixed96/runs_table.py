"""One Markdown row per online run from its online_summary.json: time, the actor's waiting share, success while
exploring, and the UCB diagnostics (means over the run's decisions).

    .venv/bin/python docs/results/mixed96/runs_table.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HEADER = ("| run | wall [min] | actor waiting [% of acting + waiting] | grasps | success exploring [%] | UCB changed the "
          "choice [%] | bonus / Q gap to the 10th pixel | member std, chosen / map mean |\n| --- | --- | --- | --- | --- | --- | --- | --- |")


def row(run: Path) -> str:
    s = json.loads((run / "online_summary.json").read_text())
    d = s.get("diagnostics", {})
    wait = s["actor_wait_s"] / max(1e-9, s["actor_wait_s"] + s["actor_act_s"])
    bonus = d.get("bonus_over_gap_10")
    return (f"| {run.name} | {s['wall_s'] / 60:.1f} | {100 * wait:.0f} | {s['grasps']} | {100 * s['grasp_success_rate']:.1f} | "
            f"{100 * d.get('changed', float('nan')):.0f} | {'-' if not bonus else f'{bonus:.2f}'} | "
            f"{d.get('member_std', float('nan')):.3f} / {d.get('member_std_mean', float('nan')):.3f} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print(HEADER)
    for folder in sys.argv[1:]:
        print(row(Path(folder)))
