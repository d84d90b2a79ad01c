"""The tables of docs/results/failure_memory/report.md from left_behind.py's output: the objects in the bin at the
first decision and at the last decision of each episode, by class and by whether the depth camera sees them.

    python docs/results/failure_memory/left_behind_table.py NAME=OUT.jsonl [NAME=OUT.jsonl ...]
"""

import json
import statistics
import sys
from collections import defaultdict

from left_behind import SEEN_THROUGH


def kind(o: dict) -> str:
    if o["class"] != "transparent":
        return o["class"]
    return "transparent, depth sees through" if o["true_depth"] < SEEN_THROUGH else "transparent, depth sees it"


def fate(o: dict) -> str:
    if o["seen"] == 0:
        return "no valid depth"
    if o["q_open"] is None:
        return "all excluded by the retry memory"
    return "best Q < 0.1" if o["q_open"] < 0.1 else "best Q >= 0.1"


def main(*runs: str) -> None:
    print("| policy | objects | in the bin at the start | left at the end | of those left: best Q < 0.1 | median best Q at the "
          "start | mean spread sigma at the start |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for run in runs:
        name, _, path = run.partition("=")
        episodes = defaultdict(list)
        for line in open(path):
            row = json.loads(line)
            episodes[row["scene_seed"]].append(row)
        first = defaultdict(list)
        last = defaultdict(list)
        for decisions in episodes.values():
            for o in decisions[0]["objects"]:
                first[kind(o)].append(o)
            for o in decisions[-1]["objects"]:
                last[kind(o)].append(o)
        for k in sorted(first):
            qs = [o["q_seen"] for o in first[k] if o["q_seen"] is not None]
            sig = [o["sigma"] for o in first[k] if o["sigma"] is not None]
            low = sum(fate(o) == "best Q < 0.1" for o in last[k])
            print(f"| {name} | {k} | {len(first[k])} | {len(last[k])} | {low} | {statistics.median(qs):.3f} | "
                  f"{statistics.mean(sig):.4f} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(*sys.argv[1:])
