"""Re-stage the model cards of shipped checkpoints with a new evaluation (docs/results/stop_rule, issue 14).

    python docs/results/stop_rule/refresh_cards.py EVAL NAME [NAME ...]

For each NAME, `pretrained/NAME` is staged as `uncgrasp/NAME` (`uncgrasp-hub stage-checkpoint`'s own code,
which verifies the checkpoint first) with `EVAL/NAME_minq/metrics.json` as its card's metrics, and its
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
    args = p.parse_args()
    for name in args.names:
        shipped = PRETRAINED / name
        metrics = json.loads((args.eval_dir / f"{name}_minq" / "metrics.json").read_text())
        if Path(metrics["policy_path"]).name != name:
            raise SystemExit(f"{args.eval_dir / f'{name}_minq'} evaluated {metrics['policy_path']}, not {shipped}")
        online = old_online_run(shipped / "README.md")
        with tempfile.TemporaryDirectory() as tmp:
            staged = stage_checkpoint(shipped, Path(tmp) / name, f"uncgrasp/{name}",
                                      {**({"online_run": online} if online else {}), **metrics})
            for f in ("README.md", "metrics.json"):
                shutil.copy2(staged / f, shipped / f)
        print(f"{shipped}: card and metrics.json from {args.eval_dir / f'{name}_minq'}")


if __name__ == "__main__":
    main()
