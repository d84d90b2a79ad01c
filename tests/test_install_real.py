"""A real-cell install (`pip install ".[real]"`, no `[sim]` extra) registers everything with LeRobot.

The check runs in a fresh interpreter in which MuJoCo and robosuite cannot be found (every import
finder is wrapped so that it answers "no such module" for them, as Python does when a package is
not installed): importing the plugin must register the policy, both env configs and both robot
configs, build the real cell's config, its robot object and its grasp env, and never import either
simulator package.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

HIDDEN = ("mujoco", "robosuite")

SCRIPT = textwrap.dedent(
    """
    import json, sys

    HIDDEN = {hidden!r}


    class NotInstalled:
        '''Wraps an import finder: the hidden packages are not there (find_spec None).'''

        def __init__(self, finder):
            self.finder = finder

        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in HIDDEN:
                return None
            find_spec = getattr(self.finder, "find_spec", None)
            return find_spec(name, path, target) if find_spec is not None else None

        def __getattr__(self, attr):
            return getattr(self.finder, attr)


    sys.meta_path[:] = [NotInstalled(f) for f in sys.meta_path]
    report = {{}}
    try:
        import mujoco  # noqa: F401
        report["hidden_works"] = False
    except ModuleNotFoundError:
        report["hidden_works"] = True
    import lerobot_policy_uncgrasp  # noqa: F401  (what LeRobot's plugin discovery imports)
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.configs import EnvConfig
    from lerobot.robots.config import RobotConfig
    from lerobot.robots.utils import make_robot_from_config

    report["policy"] = "uncgrasp" in PreTrainedConfig.get_known_choices()
    report["envs"] = sorted(k for k in EnvConfig.get_known_choices() if k.startswith("uncgrasp"))
    report["robots"] = sorted(k for k in RobotConfig.get_known_choices() if k.startswith("franka_suction"))

    robot_config = RobotConfig.get_choice_class("franka_suction_cell")()
    report["camera"] = type(next(iter(robot_config.cameras.values()))).__name__
    robot = make_robot_from_config(robot_config)  # drivers are imported on connect() only
    report["robot"] = type(robot).__name__
    report["connected"] = robot.is_connected

    import gymnasium as gym

    env_config = EnvConfig.get_choice_class("uncgrasp_cell")(robot=robot_config)
    env = gym.make(env_config.gym_id, disable_env_checker=True, **env_config.gym_kwargs)
    report["env_action_shape"] = list(env.action_space.shape)

    from lerobot_uncgrasp.policy import UncGraspConfig, UncGraspPolicy, make_uncgrasp_pre_post_processors

    policy_config = UncGraspConfig(map_height=24, map_width=32, trunk_channels=[8], head_hidden=8, device="cpu")
    UncGraspPolicy(policy_config)
    make_uncgrasp_pre_post_processors(policy_config)

    report["imported"] = sorted(m for m in sys.modules if m.partition(".")[0] in HIDDEN)
    try:
        import lerobot_uncgrasp.sim  # noqa: F401
        report["sim_importable"] = True
    except ModuleNotFoundError:
        report["sim_importable"] = False
    print("REPORT " + json.dumps(report))
    """
)


def test_real_install_registers_everything_without_the_simulator():
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT.format(hidden=HIDDEN)], capture_output=True, text=True, env=env, timeout=240
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    line = next(x for x in run.stdout.splitlines() if x.startswith("REPORT "))
    report = json.loads(line.removeprefix("REPORT "))
    assert report["hidden_works"] and not report["sim_importable"], "the simulator was not hidden"
    assert report["policy"]
    assert report["envs"] == ["uncgrasp_bin", "uncgrasp_cell"]
    assert report["robots"] == ["franka_suction_cell", "franka_suction_cell_sim"]
    assert report["camera"] == "RealSenseCameraConfig"
    assert report["robot"] == "FrankaSuctionCell" and report["connected"] is False
    assert report["env_action_shape"] == [5]
    assert report["imported"] == []
