"""Entry point for LeRobot's plugin discovery.

`lerobot.utils.import_utils.register_third_party_plugins()` imports every installed distribution
whose name starts with `lerobot_policy_`, using that name as the module name. Importing this
module registers the policy, the simulated env and the robots of uncgrasp with LeRobot.
"""

from lerobot_uncgrasp.registry import register_all

register_all()
