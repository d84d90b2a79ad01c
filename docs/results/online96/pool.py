"""Pool the evaluations of several run seeds of one method: mean and 95 % CI over run seeds x scenes.

    .venv/bin/python docs/results/online96/pool.py OUT EVAL_DIR [EVAL_DIR ...]

Each EVAL_DIR is a `docs/results/twin/run_scenes.py` output (episodes/*.pkl); OUT gets metrics.json from
`eval.metrics.aggregate` over all their episodes together, as if one evaluation had run them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "twin"))
from run_scenes import saved_episodes  # noqa: E402

from lerobot_uncgrasp.eval.metrics import aggregate  # noqa: E402


def main(out: str, *folders: str) -> None:
    episodes = [e for f in folders for _, e in sorted(saved_episodes(f).items())]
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
