"""The `uncgrasp` LeRobot policy, laid out like LeRobot's own policies.

    policy = UncGraspPolicy(UncGraspConfig(critic="qr"))     # or make_policy / from_pretrained
    pre, post = make_uncgrasp_pre_post_processors(policy.config)
    batch = pre(maps.to_policy_batch())                       # color, height, mask
    action = post(policy.select_action(batch))                # (1, 5) x, y, z, alpha, beta
    policy.last_selection                                     # pixel, q, uncertainty, delta, no_grasp
    policy.predict_maps(batch)                                # q, v_*, q_ucb, action_map, member_*
    loss, logs = policy.forward(batch_with_targets_or_grasps) # dense targets and/or transitions
"""

from lerobot_uncgrasp.policy.configuration_uncgrasp import UncGraspConfig
from lerobot_uncgrasp.policy.modeling_uncgrasp import UncGraspPolicy
from lerobot_uncgrasp.policy.processor_uncgrasp import make_uncgrasp_pre_post_processors

__all__ = ["UncGraspConfig", "UncGraspPolicy", "make_uncgrasp_pre_post_processors"]
