"""`uncgrasp-record`: drive the cell (real or twin) with a policy, write grasp episodes (`lerobot_uncgrasp.robot.record`).

    uncgrasp-record --robot.type=franka_suction_cell_sim --policy.path=outputs/train/x/checkpoints/last/pretrained_model \
        --repo_id=user/grasps --num_bins=2 --policy.uncertainty=epistemic --policy.ucb_schedule=cosine
    uncgrasp-record --robot.type=franka_suction_cell --robot.robot_ip=172.16.0.2 --policy.path=user/uncgrasp-policy \
        --repo_id=user/real_grasps --operator_labels=true --push_to_hub=true --sync_every_min=10
"""

from lerobot.configs import parser

from lerobot_uncgrasp.cli import run_command
from lerobot_uncgrasp.registry import register_all
from lerobot_uncgrasp.robot.record import RecordGraspsConfig, record_grasps

register_all()  # the cell robots (--robot.type) and the policy must be known before parsing


@parser.wrap()
def record(cfg: RecordGraspsConfig) -> dict:
    return record_grasps(cfg)


def main() -> None:
    run_command(record)


if __name__ == "__main__":
    main()
