"""`uncgrasp-ablate`: the paper's experiments, one command each (`lerobot_uncgrasp.eval.ablate`).

    uncgrasp-ablate --experiment=uncertainty            # MV and QR: offline, sac, UCB epistemic /
                                                        # aleatoric / total, epistemic adaptive
    uncgrasp-ablate --experiment=data                   # epistemic adaptive, a checkpoint every 500 steps
    uncgrasp-ablate --experiment=quantiles              # QR with K = 10, 20, 100
    uncgrasp-ablate --experiment=uncertainty --quick    # the same at a scale that finishes in minutes
"""

from pathlib import Path

from lerobot.configs import parser

from lerobot_uncgrasp.cli import run_command
from lerobot_uncgrasp.eval.ablate import AblateConfig, run_ablation


@parser.wrap()
def ablate(cfg: AblateConfig) -> Path:
    return run_ablation(cfg)


def main() -> None:
    run_command(ablate, bare_flags=("--quick",))


if __name__ == "__main__":
    main()
