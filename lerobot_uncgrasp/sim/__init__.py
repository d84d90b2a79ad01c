"""The simulation twin of the suction cell (robosuite models, MuJoCo physics, a D415 model).

Public API:
- `BinScene(SceneConfig(...))`: reset(seed, object_set, num_objects), render(), observe(),
  render_empty_bin(), empty_bin_maps(), execute_grasp(action) -> GraspOutcome, object_states().
- `oracle_action(scene)`: the ground-truth grasp.
- `UncGraspBinEnv`: the gymnasium env; gym ids `uncgrasp_bin/{regular,hard,mixed}` are registered
  by importing `lerobot_uncgrasp.envs.configs` (LeRobot's EnvConfig "uncgrasp_bin").
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from lerobot_uncgrasp.cell.grasp import GraspOutcome  # noqa: E402  (the project's one outcome type; the twin fills its twin-only fields)
from lerobot_uncgrasp.sim.camera import D415DepthModel, scale_intrinsics  # noqa: E402
from lerobot_uncgrasp.sim.env import UncGraspBinEnv  # noqa: E402
from lerobot_uncgrasp.sim.oracle import oracle_action  # noqa: E402
from lerobot_uncgrasp.sim.scene import BinScene, ObjectState, SceneConfig  # noqa: E402
from lerobot_uncgrasp.sim.suction import SealResult, SuctionParams  # noqa: E402

__all__ = [
    "BinScene", "D415DepthModel", "GraspOutcome", "ObjectState", "SceneConfig", "SealResult", "SuctionParams", "UncGraspBinEnv",
    "oracle_action", "scale_intrinsics",
]
