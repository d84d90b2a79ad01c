"""The `uncgrasp` LeRobot policy, laid out like LeRobot's own policies."""

from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy
from lerobot_uncgrasp.policy.processor_uncgrasp import make_uncgrasp_pre_post_processors

__all__ = ["UncGraspConfig", "UncGraspPolicy", "make_uncgrasp_pre_post_processors"]
