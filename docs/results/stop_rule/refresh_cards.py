"""Re-stage the model cards of shipped checkpoints with a new evaluation (docs/results/stop_rule, issue 14).

    python docs/results/stop_rule/refresh_cards.py EVAL NAME [NAME ...] [--suffix _minq]

For each NAME, `pretrained/NAME` is staged as `uncgrasp/NAME` (`uncgrasp-hub stage-checkpoint`'s own code,
which verifies the checkpoint first) with `EVAL/NAME<suffix>/metrics.json` as its card's metrics, and its
README.md and metrics.json replace the shipped ones. The weights and configs are left as they are. An online
checkpoint's `online_run.*` rows came from the run's training_state, which `pretrained/` does not keep: they
are carried over from the old card.
"""

import argparse
import json
import re
import shutil
import tempfile
from pathlib import Path

from lerobot_uncgrasp.hub.transfer import stage_checkpoint

PRETRAINED = Path(__file__).resolve().parents[3] / "pretrained"


def old_online_run(card: Path) -> dict:
    rows = re.findall(r"^\| online_run\.(\w+) \| ([^|]+) \|$", card.read_text(), flags=re.MULTILINE)
    return {k: int(v) if v.strip().isdigit() else v.strip() for k, v in rows}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("eval_dir", type=Path)
    p.add_argument("names", nargs="+")
    p.add_argument("--suffix", default="_minq", help="the evaluation folder of NAME is EVAL/NAME<suffix>")
    args = p.parse_args()
    for name in args.names:
        shipped = PRETRAINED / name
        evaluation = args.eval_dir / f"{name}{args.suffix}"
        metrics = json.loads((evaluation / "metrics.json").read_text())
        if Path(metrics["policy_path"]).name != name:
            raise SystemExit(f"{evaluation} evaluated {metrics['policy_path']}, not {shipped}")
        online = old_online_run(shipped / "README.md")
        with tempfile.TemporaryDirectory() as tmp:
            staged = stage_checkpoint(shipped, Path(tmp) / name, f"uncgrasp/{name}",
                                      {**({"online_run": online} if online else {}), **metrics})
            for f in ("README.md", "metrics.json"):
                shutil.copy2(staged / f, shipped / f)
        print(f"{shipped}: card and metrics.json from {evaluation}")


if __name__ == "__main__":
    main()
