"""`arm` mode: robosuite's Panda with OSC runs the same grasp primitive and seal physics."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from lerobot_uncgrasp.sim import BinScene, SceneConfig
from lerobot_uncgrasp.sim.models.objects import ObjectSpec

TINY = dict(camera_width=160, camera_height=120, map_height=24, map_width=32)
UP = (1.0, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def arm_scene():
    s = BinScene(SceneConfig(mode="arm", **TINY))
    yield s
    s.close()


def test_arm_grasps_a_box_and_clears_the_view(arm_scene):
    s = arm_scene
    box = ObjectSpec("box", (0.035, 0.035, 0.02), (0.2, 0.6, 0.3, 1.0), 400.0)
    s.reset(seed=0, specs=[box], poses=[(0.5, 0.02, 0.021, *UP)])
    obj = s.object_states()[0]
    empty_before = s.empty_bin_maps()
    outcome = s.execute_grasp(np.array([0.5, 0.02, obj.position[2] + 0.02, 0.0, 0.0], dtype=np.float32))
    assert outcome.success, outcome.reason
    assert s.objects_remaining == 0
    # The arm is parked out of the camera's view: the bin looks empty again.
    maps = s.observe()
    valid = maps.mask & empty_before.mask
    assert np.abs(maps.height[valid] - empty_before.height[valid]).max() < 0.02


def test_arm_refuses_unreachable_poses(arm_scene):
    s = arm_scene
    s.reset(seed=1, object_set="regular", num_objects=2)
    qpos = s.data.qpos.copy()
    far_tilted = np.array([0.69, 0.14, 0.2, 0.0, 0.58], dtype=np.float32)  # wrist behind the far corner
    outcome = s.execute_grasp(far_tilted)
    assert outcome.refused and "unreachable" in outcome.reason
    np.testing.assert_array_equal(s.data.qpos, qpos)
    floating = BinScene(SceneConfig(mode="floating", **TINY))
    floating.reset(seed=1, object_set="regular", num_objects=2)
    assert floating.check_action(far_tilted) is None  # the floating cup has no arm to reach with
    floating.close()


def test_arm_link_collisions_fail_the_attempt(arm_scene):
    s = arm_scene
    tall = ObjectSpec("box", (0.04, 0.08, 0.1), (0.5, 0.5, 0.5, 1.0), 2000.0)  # a 20 cm block beside the target
    small = ObjectSpec("box", (0.025, 0.025, 0.02), (0.2, 0.6, 0.3, 1.0), 400.0)
    s.reset(seed=2, specs=[tall, small], poses=[(0.40, 0.0, 0.1005, *UP), (0.49, 0.0, 0.0205, *UP)])
    # Straight down onto the small box: the cup fits beside the block, the hand above it does not.
    outcome = s.execute_grasp(np.array([0.49, 0.0, 0.04, 0.0, 0.0], dtype=np.float32))
    assert not outcome.success and not outcome.refused
    assert outcome.reason == "arm collided with obj0_main"


def test_arm_mode_same_seed_same_outcome(arm_scene):
    from lerobot_uncgrasp.sim import oracle_action

    s = arm_scene
    runs = []
    for _ in range(2):
        s.reset(seed=4, object_set="regular", num_objects=3)
        qpos = s.data.qpos.copy()
        outcome = s.execute_grasp(oracle_action(s))
        runs.append((qpos, (outcome.success, outcome.reason, outcome.object_id), s.data.qpos.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
