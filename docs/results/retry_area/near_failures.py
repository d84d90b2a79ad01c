"""How often an attempt holds by the number of earlier failures of its episode near it (docs/results/retry_area).

    python docs/results/retry_area/near_failures.py ATTEMPTS.jsonl [--radius_mm 31 44 59] [--cell_mm 3.125]

ATTEMPTS.jsonl: one attempt per line in episode order, with `scene_seed`, `pixel` (row, col) and `success`, as
docs/results/offline_labels/pick_outcomes.py writes them. Prints a Markdown table: for each radius, the attempts with
0, 1, 2 and 3 or more earlier failures of the same episode within it, and the share of them that held.
"""

import argparse
import json
import math
from collections import defaultdict


def by_earlier_failures(attempts: list[dict], radius_cells: float) -> dict[int, list[int]]:
    """{0, 1, 2, 3: [attempts, held]}: 3 stands for three or more."""
    episodes = defaultdict(list)
    for a in attempts:
        episodes[a["scene_seed"]].append(a)
    counts = {k: [0, 0] for k in range(4)}
    for episode in episodes.values():
        failures = []
        for a in episode:
            near = sum(math.dist(f, a["pixel"]) <= radius_cells for f in failures)
            counts[min(near, 3)][0] += 1
            counts[min(near, 3)][1] += int(a["success"])
            if not a["success"]:
                failures.append(a["pixel"])
    return counts


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("attempts")
    p.add_argument("--radius_mm", type=float, nargs="+", default=[31.25, 43.75, 59.375])
    p.add_argument("--cell_mm", type=float, default=3.125, help="the map's cell (96x128 over 0.3 x 0.4 m)")
    args = p.parse_args()
    attempts = [json.loads(line) for line in open(args.attempts)]
    print("| radius [mm] | 0 earlier failures within it | 1 | 2 | 3 or more |")
    print("| --- | --- | --- | --- | --- |")
    for r in args.radius_mm:
        counts = by_earlier_failures(attempts, r / args.cell_mm)
        cells = [f"{held} / {n} ({100 * held / n:.1f} %)" if n else "-" for n, held in counts.values()]
        print(f"| {r:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
