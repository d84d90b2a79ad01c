"""What the real cell and its twin share as LeRobot robots: features, the grasp checks, the outcome."""

from __future__ import annotations

import logging

from lerobot.robots.robot import Robot
from lerobot.utils.errors import DeviceNotConnectedError

from lerobot_uncgrasp.cell.grasp import GraspCommand, GraspOutcome, GraspRefused, check_grasp
from lerobot_uncgrasp.cell.spec import load_cell
from lerobot_uncgrasp.robot.config import SuctionCellConfig
from lerobot_uncgrasp.robot.observation import cell_action_features, cell_observation_features

logger = logging.getLogger(__name__)


class SuctionCellRobot(Robot):
    """A suction cell whose action is a whole grasp primitive.

    `send_action({"x", "y", "z", "alpha", "beta"})` (or any (5,) array) checks the grasp, runs it,
    and returns the executed action; what happened (the reward among it) is in `last_outcome`.
    A refused grasp raises `GraspRefused` before anything moves (`last_outcome.executed` is False).
    """

    config_class = SuctionCellConfig

    def __init__(self, config: SuctionCellConfig):
        super().__init__(config)
        self.config = config
        self.cell = load_cell(config.cell)
        grid = self.cell.grid
        if config.map_height is not None:
            grid = grid.resized(config.map_height, config.map_width)
        self.grid = grid
        self.last_outcome: GraspOutcome | None = None
        # The maps of the last observation since the last executed grasp: a grasp must lie on that
        # surface (check_grasp). Cleared once a grasp ran, since the scene changed.
        self.last_maps = None

    @property
    def camera_shape(self) -> tuple[int, int]:
        return (self.cell.camera.height, self.cell.camera.width)

    @property
    def observation_features(self) -> dict:
        return cell_observation_features(self.grid.shape, self.camera_shape if self.config.include_camera_frames else None)

    @property
    def action_features(self) -> dict:
        return cell_action_features()

    def _require_connected(self) -> None:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected; call connect() first")

    def check_action(self, action) -> GraspCommand:
        """The grasp command of `action` if every safety check passes, else `GraspRefused`."""
        cmd = GraspCommand.from_action(action)
        check_grasp(cmd, self.cell, self.last_maps, self.grid)
        self._check_reachable(cmd)
        return cmd

    def bin_clear(self, obs: dict) -> bool | None:
        """Whether the bin in `obs` is empty (None: this cell cannot tell)."""
        return None

    def _check_reachable(self, cmd: GraspCommand) -> None:
        """Hardware-specific checks (joint limits); raise GraspRefused. Nothing moves here."""

    def _execute_grasp(self, cmd: GraspCommand) -> GraspOutcome:
        raise NotImplementedError

    def send_action(self, action) -> dict[str, float]:
        self._require_connected()
        cmd = GraspCommand.from_action(action)
        try:
            self.check_action(cmd)
        except GraspRefused as e:
            self.last_outcome = GraspOutcome(command=cmd, executed=False, error=str(e))
            logger.warning("%s", e)
            raise
        self.last_maps = None
        self.last_outcome = self._execute_grasp(cmd)
        return cmd.as_dict()
