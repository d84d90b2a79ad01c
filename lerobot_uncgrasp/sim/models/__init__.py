"""robosuite models of the cell: the suction-cup gripper, the bin arena and the object sets.

Models only describe geometry and materials; `lerobot_uncgrasp.sim.scene` combines them into a
task (as robosuite separates models from tasks).
"""

from lerobot_uncgrasp.sim.models.bin_arena import BinArena
from lerobot_uncgrasp.sim.models.objects import OBJECT_SETS, ObjectSpec, build_object, sample_object_specs
from lerobot_uncgrasp.sim.models.suction_cup import SuctionCupGripper

__all__ = ["OBJECT_SETS", "BinArena", "ObjectSpec", "SuctionCupGripper", "build_object", "sample_object_specs"]
