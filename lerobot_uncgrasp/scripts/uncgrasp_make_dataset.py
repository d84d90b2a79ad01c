"""`uncgrasp-make-dataset`: render bins in the twin, label them, write a LeRobotDataset (`lerobot_uncgrasp.datasets.make_dataset`).

    uncgrasp-make-dataset --repo_id=local/uncgrasp_pretrain_regular --num_scenes=300
    uncgrasp-make-dataset --config_path=configs/make_dataset.json --num_scenes=20 --root=/tmp/ds
"""

from pathlib import Path

from lerobot.configs import parser

from lerobot_uncgrasp.cli import run_command
from lerobot_uncgrasp.datasets.make_dataset import MakeDatasetConfig, make_dataset


@parser.wrap()
def make(cfg: MakeDatasetConfig) -> Path:
    import torch

    # The generator's tensors are small (one map at a time): one thread avoids OpenMP spinning
    # against MuJoCo and the renderer, which made the labels 10-40x slower on a busy 2-core machine.
    torch.set_num_threads(1)
    root = make_dataset(cfg)
    print(f"dataset at {root}")
    return root


def main() -> None:
    run_command(make)


if __name__ == "__main__":
    main()
