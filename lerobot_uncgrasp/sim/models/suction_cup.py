"""The Schmalz-style bellows suction cup as a robosuite `GripperModel` (released robosuite has none)."""

from __future__ import annotations

from robosuite.models.grippers import GRIPPER_MAPPING
from robosuite.models.grippers.gripper_model import GripperModel
from robosuite.utils.mjcf_utils import array_to_string, find_elements

from lerobot_uncgrasp.cell.spec import cell_dir

SUCTION_CUP_XML = cell_dir() / "assets" / "suction_cup.xml"
ADAPTER_TOP = 0.07  # flange -> top of the bellows (adapter + shaft), metres


class SuctionCupGripper(GripperModel):
    """A bellows suction cup: `diameter` and `bellows_length` in metres, vacuum in kPa.

    It has no MuJoCo actuator: the vacuum is a weld constraint that the grasp primitive switches on
    when the seal model says the lip conforms, and breaks when the load exceeds what the vacuum
    holds (see `lerobot_uncgrasp.sim.suction`). Local +z is the approach axis; the `eef` body is on
    the lip.
    """

    def __init__(self, idn=0, diameter: float = 0.03, bellows_length: float = 0.02, vacuum_pressure_kpa: float = 60.0):
        if diameter <= 0 or bellows_length <= 0 or vacuum_pressure_kpa <= 0:
            raise ValueError(f"Cup diameter, bellows length and vacuum must be positive: {diameter}, {bellows_length}, {vacuum_pressure_kpa}")
        super().__init__(str(SUCTION_CUP_XML), idn=idn)
        self.diameter = diameter
        self.bellows_length = bellows_length
        self.vacuum_pressure_kpa = vacuum_pressure_kpa
        r, h = diameter / 2, bellows_length / 2
        for geom_name in ("bellows_vis", "bellows_col"):
            geom = find_elements(self.worldbody, "geom", {"name": self.correct_naming(geom_name)}, return_first=True)
            geom.set("size", array_to_string([r, h]))
            geom.set("pos", array_to_string([0, 0, ADAPTER_TOP + h]))
        eef = find_elements(self.worldbody, "body", {"name": self.correct_naming("eef")}, return_first=True)
        eef.set("pos", array_to_string([0, 0, self.length]))

    @property
    def length(self) -> float:
        """Flange to lip, metres."""
        return ADAPTER_TOP + self.bellows_length

    def format_action(self, action):
        return action

    @property
    def init_qpos(self):
        return None

    @property
    def root_body_name(self) -> str:
        return self.correct_naming("suction_cup")

    @property
    def _important_geoms(self):
        return {"left_finger": [], "right_finger": [], "left_fingerpad": [], "right_fingerpad": [], "cup": ["bellows_col"]}


# Let robosuite robots be built with gripper_types="SuctionCupGripper".
GRIPPER_MAPPING.setdefault("SuctionCupGripper", SuctionCupGripper)
