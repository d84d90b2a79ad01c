"""Pool the evaluations of several run seeds of one method: mean and 95 % CI over run seeds x scenes.

    .venv/bin/python docs/results/online96/pool.py OUT EVAL_DIR [EVAL_DIR ...]

Each EVAL_DIR is a `docs/results/twin/run_scenes.py` output (episodes/*.pkl); OUT gets metrics.json from
`eval.metrics.aggregate` over all their episodes together, as if one evaluation had run them.
"""

from __future__ import annotations

import json
import pickle
import sys
from pathlib import Path

from lerobot_uncgrasp.eval.metrics import aggregate


def main(out: str, *folders: str) -> None:
    episodes = [pickle.loads(p.read_bytes()) for f in folders for p in sorted(Path(f, "episodes").glob("*.pkl"))]
    metrics = {"sources": list(folders), **aggregate(episodes)}
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "metrics.json").write_text(json.dumps(metrics, indent=1))
    print(f"{len(episodes)} episodes: success {100 * metrics['grasp_success_rate']:.1f} ± "
          f"{100 * metrics['grasp_success_rate_ci95']:.1f} %, clearing {100 * metrics['clearing_rate']:.1f} ± "
          f"{100 * metrics['clearing_rate_ci95']:.1f} %")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(*sys.argv[1:])
