"""`uncgrasp-calibrate`: hand-eye calibration and the empty-bin height map (`lerobot_uncgrasp.robot.calibrate`).

    uncgrasp-calibrate board --out=board.png            # print this, mount it on the flange
    uncgrasp-calibrate hand-eye [--cell=NAME] [--robot_ip=IP]
    uncgrasp-calibrate empty-bin [--cell=NAME] [--robot_ip=IP] [--frames=10]
    uncgrasp-calibrate empty-bin --sim                  # the twin's empty bin (no hardware)

The first word is the `--command=` choice (`uncgrasp-calibrate --command=hand-eye` is the same). Both
calibrations write into the cell folder (`robots/<cell>/`), which the real cell and the twin read.
"""

import json
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser

from lerobot_uncgrasp.cli import run_command

COMMANDS = ("board", "hand-eye", "empty-bin")


@dataclass
class CalibrateConfig:
    command: str = ""  # one of COMMANDS
    cell: str = "franka_suction_cell"  # a cell name under robots/ or a cell folder
    robot_ip: str | None = None  # None: robots/<cell>/robot.json's
    frames: int = 10  # empty-bin: observations the median is taken over
    sim: bool = False  # empty-bin: the twin's empty bin instead of the real cell's
    out: Path = Path("charuco_board.png")  # board: the printable image

    def __post_init__(self):
        if self.command not in COMMANDS:
            raise ValueError(f"Give the command first (or --command=): one of {', '.join(COMMANDS)}; got {self.command!r}")
        if self.sim and self.command != "empty-bin":
            raise ValueError("The twin has no board to calibrate against; --sim works for empty-bin only")
        if self.frames < 1:
            raise ValueError(f"frames must be at least 1, got {self.frames}")


@parser.wrap()
def calibrate(cfg: CalibrateConfig) -> Path | dict:
    import cv2

    from lerobot_uncgrasp.cell.spec import load_cell
    from lerobot_uncgrasp.robot.calibrate import (
        board_image,
        calibrate_hand_eye_on_robot,
        empty_bin_height,
        record_empty_bin,
        write_empty_bin,
    )
    from lerobot_uncgrasp.robot.settings import load_robot_settings

    cell = load_cell(cfg.cell)
    if cfg.command == "board":
        cv2.imwrite(str(cfg.out), board_image(load_robot_settings(cell.directory).charuco))
        print(cfg.out)
        return cfg.out
    if cfg.sim:
        from lerobot_uncgrasp.sim.scene import BinScene

        scene = BinScene(cell=cell)
        try:
            scene.reset(seed=0, num_objects=1)
            path = write_empty_bin(cell.directory, empty_bin_height([scene.empty_bin_maps()]))
        finally:
            scene.close()
        print(path)
        return path
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_uncgrasp.robot.config import FrankaSuctionCellConfig

    # LeRobot's factory finds the robot class by name: calibration never imports the robot module,
    # which imports calibration (robot.calibrate()).
    robot = make_robot_from_config(FrankaSuctionCellConfig(cell=str(cell.directory), robot_ip=cfg.robot_ip))
    robot.connect(calibrate=False)
    try:
        if cfg.command == "hand-eye":
            r = calibrate_hand_eye_on_robot(robot)
            result = {"T_base_camera": r.T_base_camera.round(4).tolist(), "residual_mm": r.residual_mm, "poses": r.num_poses}
            print(json.dumps(result))
            return result
        input("Empty the bin, then press Enter ")
        path = record_empty_bin(robot, cfg.frames)
        print(path)
        return path
    finally:
        robot.disconnect()


def main() -> None:
    run_command(calibrate, bare_flags=("--sim",), subcommands=True)


if __name__ == "__main__":
    main()
