"""The twin as an honest benchmark: every object class can be held, the oracle predicts what happens,
clearing counts only what was in the bin, and attempts are attributed to object classes."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from lerobot_uncgrasp.sim import BinScene, SceneConfig, oracle_action
from lerobot_uncgrasp.sim.models.objects import (
    HARD_KINDS,
    MIN_CURVED_RADIUS,
    OBJECT_CLASSES,
    REGULAR_KINDS,
    ObjectSpec,
    sample_object_spec,
)
from lerobot_uncgrasp.sim.oracle import lift_acceleration
from lerobot_uncgrasp.sim.suction import COLLISION_GROUP, predicted_lift_load

TINY = dict(camera_width=160, camera_height=120, map_height=24, map_width=32)
UP = (1.0, 0.0, 0.0, 0.0)
LYING = (0.7071068, 0.0, 0.7071068, 0.0)  # a capsule's axis (z) turned onto x: it lies on its side


@pytest.fixture(scope="module")
def scene():
    s = BinScene(SceneConfig(**TINY))
    yield s
    s.close()


def _oracle_grasp(scene):
    action, chosen, _ = oracle_action(scene, return_all=True)
    assert chosen is not None and chosen.predicted_hold, "the oracle found no grasp it predicts to hold"
    return scene.execute_grasp(action), chosen


@pytest.mark.parametrize("kind", REGULAR_KINDS + HARD_KINDS)
def test_every_object_kind_has_a_grasp_that_seals_and_holds(scene, kind):
    spec = sample_object_spec(np.random.default_rng(3), kind)
    scene.reset(seed=1, specs=[spec])  # dropped at random, settled
    assert scene.objects_total == 1
    outcome, _ = _oracle_grasp(scene)
    assert outcome.success and outcome.sealed, f"{kind}: {outcome.reason}"
    assert scene.objects_picked == 1 and scene.objects_by_class("picked") == {OBJECT_CLASSES[kind]: 1}


@pytest.mark.parametrize("spec", [
    ObjectSpec("ball", (MIN_CURVED_RADIUS,), (0.3, 0.3, 0.9, 1.0), 400.0),  # the smallest ball of the hard set
    ObjectSpec("capsule", (MIN_CURVED_RADIUS, 0.03), (0.3, 0.9, 0.3, 1.0), 500.0),  # the thinnest capsule
], ids=["smallest_ball", "thinnest_capsule"])
def test_the_roundest_curved_objects_still_seal(scene, spec):
    scene.reset(seed=2, specs=[spec], poses=[(0.5, 0.0, spec.size[0] + 0.001, *(LYING if spec.kind == "capsule" else UP))])
    outcome, _ = _oracle_grasp(scene)
    assert outcome.success, outcome.reason


@pytest.mark.parametrize("spec", [
    ObjectSpec("ball", (0.021,), (0.3, 0.3, 0.9, 1.0), 400.0),
    ObjectSpec("capsule", (0.021, 0.03), (0.3, 0.9, 0.3, 1.0), 500.0),
], ids=["ball_r21", "capsule_r21"])
def test_curved_surfaces_rounder_than_the_cups_minimum_workpiece_radius_do_not_seal(scene, spec):
    # The SPB1 30 datasheet's minimum convex workpiece radius is 25 mm: a 21 mm ball or capsule, met
    # square from above at its top, is beyond what the bellows conforms to.
    assert MIN_CURVED_RADIUS > 0.025
    scene.reset(seed=2, specs=[spec], poses=[(0.5, 0.0, spec.size[0] + 0.001, *(LYING if spec.kind == "capsule" else UP))])
    top = scene.object_states()[0].position + np.array([0.0, 0.0, spec.size[0]])
    seal = scene.predict_seal(np.array([*top, 0.0, 0.0]))
    assert not seal.sealed and ("bulges" in seal.reason or "not flat" in seal.reason), seal.reason


def test_an_off_centre_heavy_block_tears_off_its_light_end_and_holds_near_its_centre_of_mass(scene):
    spec = ObjectSpec("l_block", (0.065, 0.022, 0.018), (0.5, 0.5, 0.5, 1.0), 250.0, heavy_ratio=8.0)  # 0.46 kg
    scene.reset(seed=0, specs=[spec], poses=[(0.5, 0.0, 0.019, *UP)])
    state = scene.object_states()[0]
    m, d = scene.model, scene.data
    light_arm = np.flatnonzero((m.geom_bodyid == state.body_id) & (m.geom_group == COLLISION_GROUP))[0]
    assert m.geom_size[light_arm][0] == pytest.approx(0.065)
    # The far end of the light arm, a cup radius in from its tip, on its top face.
    tip = d.geom_xpos[light_arm] + d.geom_xmat[light_arm].reshape(3, 3) @ [0.065 - 0.017, 0.0, 0.018]
    end = scene.frame.to_base(tip)
    com = scene.frame.to_world(state.com)
    far = predicted_lift_load(scene.suction, state.mass, com, tip, np.array([0.0, 0.0, -1.0]), lift_acceleration(scene))
    assert far > 1.0, f"the light end should be predicted to tear off (load {far:.2f}, {state.mass:.2f} kg)"
    light_end = scene.execute_grasp(np.array([*end, 0.0, 0.0], dtype=np.float32))
    assert light_end.sealed and light_end.tore_off and not light_end.success, light_end.reason
    outcome, chosen = _oracle_grasp(scene)
    assert outcome.success and chosen.load < 1.0, outcome.reason


def test_clearing_counts_only_what_settled_in_the_bin(scene):
    inside = ObjectSpec("box", (0.03, 0.03, 0.02), (0.8, 0.3, 0.2, 1.0), 400.0)
    outside = ObjectSpec("ball", (0.03,), (0.2, 0.3, 0.8, 1.0), 300.0)
    # The second object is dropped onto the bin wall's outside: it falls out while the scene settles.
    scene.reset(seed=0, specs=[inside, outside], poses=[(0.5, 0.0, 0.021, *UP), (0.5, 0.3, 0.2, *UP)])
    assert len(scene.specs) == 2 and scene.objects_total == 1 and scene.objects_remaining == 1
    assert scene.objects_by_class("present") == {"regular": 1}
    outcome, _ = _oracle_grasp(scene)
    assert outcome.success and scene.objects_remaining == 0 and scene.objects_picked == scene.objects_total == 1


def test_attempts_are_attributed_to_the_object_they_aim_at(scene):
    box = ObjectSpec("box", (0.03, 0.03, 0.02), (0.8, 0.3, 0.2, 1.0), 400.0)
    clear = ObjectSpec("clear_box", (0.03, 0.03, 0.02), (0.85, 0.9, 0.95, 0.2), 300.0)
    scene.reset(seed=0, specs=[box, clear], poses=[(0.42, 0.0, 0.021, *UP), (0.58, 0.0, 0.021, *UP)])
    z = scene.object_states()[1].position[2] + 0.02
    assert scene.object_class_of(scene.target_object([0.58, 0.0, z, 0.0, 0.0])) == "transparent"
    assert scene.object_class_of(scene.target_object([0.42, 0.0, z, 0.0, 0.0])) == "regular"
    assert scene.target_object([0.5, 0.1, 0.01, 0.0, 0.0]) is None  # the bin floor
    assert scene.target_object([np.nan, 0.0, 0.01, 0.0, 0.0]) is None


def test_oracle_predicts_a_seal_the_attempt_finds_on_a_hard_bin(scene):
    scene.reset(seed=5, object_set="hard", num_objects=5)
    predicted, held = [], []
    for _ in range(3):
        action, chosen, candidates = oracle_action(scene, return_all=True)
        assert candidates and chosen is candidates[0] or not chosen.seal.sealed
        outcome = scene.execute_grasp(action)
        predicted.append(chosen.predicted_hold)
        held.append(outcome.success)
    assert all(predicted) and sum(held) >= 2, (predicted, held)


def test_a_transparent_bin_holds_only_transparent_objects(scene):
    scene.reset(seed=3, object_set="transparent", num_objects=4)
    assert scene.objects_by_class("present") == {"transparent": 4}
