"""`uncgrasp-online`: Ape-X-style online grasp learning on Ray (`lerobot_uncgrasp.online.run`).

    uncgrasp-online --config_path=configs/online_ucb_epistemic_cosine.json \
        --policy.path=outputs/train/offline_mv/checkpoints/last/pretrained_model --output_dir=outputs/online/mv_epi_cos
    uncgrasp-online --policy.path=<checkpoint> --policy.exploration=ucb --policy.uncertainty=total \
        --policy.ucb_ratio=2 --env.type=uncgrasp_bin --env.task=hard --online_steps=3000 --output_dir=...
"""

from lerobot.configs import parser

from lerobot_uncgrasp.cli import bad_input, run_command
from lerobot_uncgrasp.online.config import OnlineConfig
from lerobot_uncgrasp.online.run import run_online


@parser.wrap()
def online(cfg: OnlineConfig) -> dict:
    with bad_input():
        cfg.validate()
    return run_online(cfg)


def main() -> None:
    run_command(online)


if __name__ == "__main__":
    main()
