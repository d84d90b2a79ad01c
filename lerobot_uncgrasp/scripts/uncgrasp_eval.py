"""`uncgrasp-eval`: the evaluation protocol on predefined twin scenes (`lerobot_uncgrasp.eval.run`).

    uncgrasp-eval --policy.path=<checkpoint>/pretrained_model --env.task=hard \
        --scene_seeds='[900001,900002]' --output_dir=outputs/eval/online
    uncgrasp-eval --policy.path=oracle --output_dir=outputs/eval/oracle     # the scripted oracle
    uncgrasp-eval --policy.path=random --output_dir=outputs/eval/random     # a random valid grasp
    uncgrasp-eval --run_dir=outputs/online_mv --output_dir=...              # every checkpoint: curves
"""

import json

from lerobot.configs import parser

from lerobot_uncgrasp.cli import bad_input, run_command
from lerobot_uncgrasp.eval.run import UncGraspEvalConfig, run_eval


@parser.wrap()
def evaluate(cfg: UncGraspEvalConfig) -> dict:
    with bad_input():
        cfg.validate()
    metrics = run_eval(cfg)
    print(json.dumps({k: v for k, v in metrics.items() if k not in ("per_episode", "curve", "reference")}, indent=2))
    return metrics


def main() -> None:
    run_command(evaluate)


if __name__ == "__main__":
    main()
