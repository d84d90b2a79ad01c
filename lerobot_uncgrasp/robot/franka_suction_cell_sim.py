"""The robosuite/MuJoCo twin of the cell behind the same LeRobot `Robot` interface as the real one.

Same cell file, same features, same grasp checks (`primitive.check_grasp`, then the twin's own
reachability check), same `send_action` / `last_outcome` contract; the grasp runs in
`lerobot_uncgrasp.sim.scene.BinScene`. One bin is a scene: `reset_bin()` drops a new one, and with
`auto_refill` an empty bin is refilled (next seed) on the next `get_observation()`.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from lerobot_uncgrasp.cell.grasp import GraspCommand, GraspOutcome, GraspRefused
from lerobot_uncgrasp.robot.base import SuctionCellRobot
from lerobot_uncgrasp.robot.config import FrankaSuctionCellSimConfig
from lerobot_uncgrasp.robot.observation import maps_to_observation

logger = logging.getLogger(__name__)


class FrankaSuctionCellSim(SuctionCellRobot):
    config_class = FrankaSuctionCellSimConfig
    name = "franka_suction_cell_sim"

    def __init__(self, config: FrankaSuctionCellSimConfig):
        super().__init__(config)
        if config.num_objects < 1:
            raise ValueError(f"num_objects must be at least 1, got {config.num_objects}")
        self.scene = None
        self.scene_seed: int | None = config.seed
        self.bins_started = 0

    @property
    def camera_shape(self) -> tuple[int, int]:
        c = self.config
        return (c.camera_height or self.cell.camera.height, c.camera_width or self.cell.camera.width)

    @property
    def is_connected(self) -> bool:
        return self.scene is not None

    @property
    def is_calibrated(self) -> bool:
        return True  # the twin's camera is cell.json's camera by construction

    def connect(self, calibrate: bool = True) -> None:
        from lerobot_uncgrasp.sim.scene import BinScene, SceneConfig  # needs the [sim] extra

        c = self.config
        n = int(c.num_objects)
        self.scene = BinScene(
            SceneConfig(
                mode=c.mode, object_set=c.object_set, num_objects=(n, n), camera_width=c.camera_width,
                camera_height=c.camera_height, map_height=self.grid.height, map_width=self.grid.width,
            ),
            cell=self.cell,
        )
        self.reset_bin(c.seed)

    def calibrate(self) -> None:
        """Nothing to calibrate in the twin."""

    def configure(self) -> None:
        """Nothing to configure in the twin."""

    def disconnect(self) -> None:
        if self.scene is not None:
            self.scene.close()
            self.scene = None

    # ------------------------------------------------------------------ bins
    def reset_bin(self, seed: int | None = None) -> int:
        """Drop a new bin of `num_objects` objects; returns its seed (same seed, same bin)."""
        self._require_connected()
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0]) if self.scene_seed is None else self.scene_seed + 1
        self.scene.reset(seed=int(seed))
        self.scene_seed = int(seed)
        self.bins_started += 1
        return self.scene_seed

    @property
    def objects_remaining(self) -> int:
        self._require_connected()
        return self.scene.objects_remaining

    @property
    def objects_total(self) -> int:
        self._require_connected()
        return self.scene.objects_total

    # ------------------------------------------------------------------ observation / action
    def get_observation(self) -> dict:
        self._require_connected()
        if self.config.auto_refill and self.scene.objects_remaining == 0:
            logger.info("Bin empty: refilling with seed %s", self.reset_bin())
        maps = self.scene.observe()
        self.last_maps = maps
        if self.config.include_camera_frames:
            color, depth = self.scene.last_frame
            return maps_to_observation(maps, color, depth)
        return maps_to_observation(maps)

    def bin_clear(self, obs: dict) -> bool | None:
        return self.scene.objects_remaining == 0

    def _check_reachable(self, cmd: GraspCommand) -> None:
        reason = self.scene.check_action(cmd.as_array())
        if reason is not None:
            raise GraspRefused(f"Refused grasp {cmd}: {reason}")

    def _execute_grasp(self, cmd: GraspCommand) -> GraspOutcome:
        t0 = time.monotonic()
        so = self.scene.execute_grasp(cmd.as_array())
        if so.refused:  # the scene re-checks; this only happens if the two checks ever disagree
            raise GraspRefused(f"Refused grasp {cmd}: {so.reason}")
        phases = ["pre_grasp", "contact", "vacuum_on" if so.sealed else "vacuum_no_seal", "lift"]
        if so.success:
            phases += ["place", "drop_off"]
        return GraspOutcome(
            command=cmd,
            success=bool(so.success),
            executed=True,
            part_present_after_lift=bool(so.success),  # the twin judges the hold during the lift
            part_present_after_transport=bool(so.success),
            in_control_range_after_transport=bool(so.success),
            vacuum_lost_in_transport=bool(so.tore_off),
            note=so.reason,
            phases=phases + ["observe"],
            duration_s=time.monotonic() - t0,  # wall-clock time of the simulated grasp
        )
