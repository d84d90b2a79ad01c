"""The twin's physics and sensor: seal, tear-off, oracle, transparent depth, refusals, determinism."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from lerobot_uncgrasp.sim import BinScene, SceneConfig, oracle_action
from lerobot_uncgrasp.sim.models.objects import ObjectSpec

TINY = dict(camera_width=160, camera_height=120, map_height=24, map_width=32)
UP = (1.0, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def scene():
    s = BinScene(SceneConfig(**TINY))
    yield s
    s.close()


def box(size, density=400.0, alpha=1.0, rgba=(0.8, 0.3, 0.2)):
    return ObjectSpec("box", tuple(size), (*rgba, alpha), density)


def one_box(scene, size=(0.04, 0.04, 0.02), density=400.0):
    scene.reset(seed=0, specs=[box(size, density)], poses=[(0.5, 0.0, size[2] + 0.001, *UP)])
    return scene.object_states()[0]


def test_seal_on_flat_top_along_normal(scene):
    obj = one_box(scene)
    top = obj.position[2] + 0.02
    action = np.array([0.5, 0.0, top, 0.0, 0.0], dtype=np.float32)
    seal = scene.predict_seal(action)
    assert seal.sealed, seal.reason
    assert seal.angle < 0.05 and seal.planarity < 1e-3
    outcome = scene.execute_grasp(action)
    assert outcome.success and outcome.sealed and outcome.object_id == "obj0"
    assert scene.objects_remaining == 0


def test_no_seal_on_edge(scene):
    obj = one_box(scene)
    top = obj.position[2] + 0.02
    action = np.array([0.5 + 0.04 - 0.004, 0.0, top, 0.0, 0.0], dtype=np.float32)  # lip hangs over the edge
    assert not scene.predict_seal(action).sealed
    outcome = scene.execute_grasp(action)
    assert not outcome.success and not outcome.sealed and not outcome.refused
    assert "overhang" in outcome.reason
    assert scene.objects_remaining == 1


def test_no_seal_at_steep_angle(scene):
    obj = one_box(scene)
    top = obj.position[2] + 0.02
    action = np.array([0.5, 0.0, top, 0.55, 0.0], dtype=np.float32)  # 31 deg off the normal, within max_tilt
    outcome = scene.execute_grasp(action)
    assert not outcome.refused
    assert not outcome.success and not outcome.sealed
    assert "normal" in outcome.reason


def test_no_seal_on_a_small_ball(scene):
    ball = ObjectSpec("ball", (0.02,), (0.3, 0.3, 0.9, 1.0), 300.0)  # a 40 mm ball bulges ~7 mm into the cup
    scene.reset(seed=0, specs=[ball], poses=[(0.5, 0.0, 0.021, *UP)])
    top = scene.object_states()[0].position[2] + 0.02
    outcome = scene.execute_grasp(np.array([0.5, 0.0, top, 0.0, 0.0], dtype=np.float32))
    assert not outcome.success and not outcome.sealed
    assert "bulges" in outcome.reason or "flat" in outcome.reason


def test_heavy_object_tears_off_far_from_centre_of_mass(scene):
    size = (0.14, 0.03, 0.025)  # 2.1 kg bar
    obj = one_box(scene, size=size, density=2500.0)
    assert obj.mass > 2.0
    top = obj.position[2] + size[2]
    off_centre = scene.execute_grasp(np.array([0.5 + 0.12, 0.0, top, 0.0, 0.0], dtype=np.float32))
    assert off_centre.sealed and off_centre.tore_off and not off_centre.success
    obj = one_box(scene, size=size, density=2500.0)
    centred = scene.execute_grasp(np.array([0.5, 0.0, obj.position[2] + size[2], 0.0, 0.0], dtype=np.float32))
    assert centred.success, centred.reason


def test_oracle_success_on_regular_objects(scene):
    attempts, successes = 0, 0
    for seed in (11, 12, 13):
        scene.reset(seed=seed, object_set="regular", num_objects=8)
        while attempts < 20 and scene.objects_remaining > 0:
            outcome = scene.execute_grasp(oracle_action(scene))
            assert not outcome.refused, outcome.reason
            attempts += 1
            successes += outcome.success
        if attempts >= 20:
            break
    assert attempts == 20
    assert successes / attempts >= 0.9, f"oracle {successes}/{attempts}"


def test_transparent_objects_give_invalid_or_behind_depth(scene):
    clear, opaque = box((0.04, 0.04, 0.02), alpha=0.2, rgba=(0.9, 0.9, 0.95)), box((0.04, 0.04, 0.02))
    scene.reset(seed=3, specs=[clear, opaque], poses=[(0.4, 0.0, 0.021, *UP), (0.6, 0.0, 0.021, *UP)])
    ideal, bodies = scene.render_ground_truth()
    _, depth = scene.render()
    clear_body, opaque_body = (o.body_id for o in scene.object_states())
    for body, transparent in ((clear_body, True), (opaque_body, False)):
        px = bodies == body
        assert px.sum() > 50
        measured, truth = depth[px], ideal[px]
        on_surface = (measured > 0) & (np.abs(measured - truth) < 0.006)
        behind = measured > truth + 0.01
        if transparent:
            assert on_surface.mean() < 0.05
            assert ((measured == 0) | behind).mean() > 0.95
            assert (measured == 0).mean() > 0.2 and behind.mean() > 0.2
        else:
            assert on_surface.mean() > 0.8
            assert behind.mean() < 0.02


def test_the_camera_ablation_sees_clear_objects_and_the_env_config_reaches_it():
    """`D415DepthModel.see_through=False` (`--env.depth_sees_clear_objects=true`): a clear object gets its surface's
    depth, as an opaque one does."""
    from lerobot_uncgrasp.envs.configs import UncGraspBinEnvConfig
    from lerobot_uncgrasp.sim.camera import D415DepthModel
    from lerobot_uncgrasp.sim.env import UncGraspBinEnv

    seeing = BinScene(SceneConfig(**{**TINY, "depth_model": D415DepthModel(see_through=False)}))
    try:
        clear = box((0.04, 0.04, 0.02), alpha=0.2, rgba=(0.9, 0.9, 0.95))
        seeing.reset(seed=3, specs=[clear], poses=[(0.4, 0.0, 0.021, *UP)])
        ideal, bodies = seeing.render_ground_truth()
        _, depth = seeing.render()
        px = bodies == seeing.object_states()[0].body_id
        assert px.sum() > 50
        assert ((depth[px] > 0) & (np.abs(depth[px] - ideal[px]) < 0.006)).mean() > 0.8
    finally:
        seeing.close()
    kwargs = UncGraspBinEnvConfig(depth_sees_clear_objects=True).gym_kwargs
    assert kwargs["depth_sees_clear_objects"] is True
    sizes = {k: TINY[k] for k in ("camera_width", "camera_height", "map_height", "map_width")}
    env = UncGraspBinEnv(task="hard", num_objects=1, depth_sees_clear_objects=True, **sizes)
    try:
        assert env.scene.config.depth_model.see_through is False
    finally:
        env.close()


def test_depth_noise_grows_with_distance():
    from lerobot_uncgrasp.cell.spec import load_cell
    from lerobot_uncgrasp.sim.camera import D415DepthModel, scale_intrinsics

    cam = scale_intrinsics(load_cell().camera, 160, 120)
    model = D415DepthModel(dropout=0.0)
    rng = np.random.default_rng(0)
    near = model.apply(np.full((120, 160), 0.5), cam, rng)
    far = model.apply(np.full((120, 160), 1.2), cam, rng)
    assert near.std() < far.std()
    assert np.allclose(np.round(far / 0.001) * 0.001, far, atol=1e-6)  # 1 mm quantisation


@pytest.mark.parametrize(
    "action, words",
    [
        ([np.nan, 0.0, 0.05, 0.0, 0.0], "finite"),
        ([0.8, 0.0, 0.05, 0.0, 0.0], "workspace"),
        ([0.5, 0.2, 0.05, 0.0, 0.0], "workspace"),
        ([0.5, 0.0, 0.5, 0.0, 0.0], "z ="),
        ([0.5, 0.0, 0.05, 0.7, 0.0], "tilt"),
        ([0.5, 0.0, 0.05, 0.45, 0.45], "tilt"),
    ],
)
def test_refused_actions_move_nothing(scene, action, words):
    one_box(scene)
    qpos = scene.data.qpos.copy()
    outcome = scene.execute_grasp(np.array(action, dtype=np.float32))
    assert outcome.refused and not outcome.success
    assert words in outcome.reason
    np.testing.assert_array_equal(scene.data.qpos, qpos)


def test_wrong_action_shape_is_an_error(scene):
    one_box(scene)
    with pytest.raises(ValueError, match="x, y, z, alpha, beta"):
        scene.execute_grasp(np.zeros(4))


def test_same_seed_same_scene_same_outcomes():
    runs = []
    for _ in range(2):
        s = BinScene(SceneConfig(**TINY))
        s.reset(seed=7, object_set="mixed", num_objects=6)
        record = [s.data.qpos.copy()]
        for _ in range(2):
            o = s.execute_grasp(oracle_action(s))
            record += [(o.success, o.reason, o.object_id), s.data.qpos.copy()]
        record.append(s.render()[1])
        runs.append(record)
        s.close()
    for a, b in zip(*runs, strict=True):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b


def test_a_sensor_seed_shows_the_same_bin_under_another_draw_of_camera_noise(scene):
    """An evaluation repeat: the settled scene is the seed's, only the D415's noise is drawn anew."""
    def seen(sensor_seed):
        scene.reset(seed=7, object_set="mixed", num_objects=6, sensor_seed=sensor_seed)
        return scene.data.qpos.copy(), scene.render()[1]

    (pose0, depth0), (pose1, depth1), (_, depth1b) = seen(None), seen(1), seen(1)
    np.testing.assert_array_equal(pose0, pose1)
    np.testing.assert_array_equal(depth1, depth1b)
    valid = (depth0 > 0) & (depth1 > 0)
    assert (depth0[valid] != depth1[valid]).mean() > 0.1  # other noise
    assert np.abs(depth0[valid] - depth1[valid]).mean() < 0.003  # on the same surfaces
    assert not np.array_equal(seen(2)[1], depth1)


def test_empty_bin_has_no_objects(scene):
    scene.reset(seed=1, object_set="regular", num_objects=5)
    empty = scene.empty_bin_maps()
    full = scene.observe()
    valid = empty.mask & full.mask
    assert np.median(empty.height[empty.mask]) < 0.005
    assert (full.height[valid] > empty.height[valid] + 0.01).mean() > 0.05


def test_a_failed_press_shifts_the_object_as_the_real_primitive_does(scene):
    """No seal: the cup still presses `contact_push` past the first touch, so a light object moves
    (a greedy policy would otherwise face the same unchanged pile after every failure)."""
    import json

    from lerobot_uncgrasp.cell.spec import cell_dir

    robot = json.loads((cell_dir() / "robot.json").read_text())
    assert scene.config.contact_push == pytest.approx(robot["contact_push"])
    lying = (np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)  # axis along y
    cylinder = ObjectSpec("cylinder", (0.014, 0.05), (0.8, 0.3, 0.2, 1.0), 300.0)  # thinner than the bellows conforms to
    scene.reset(seed=0, specs=[cylinder], poses=[(0.5, 0.0, 0.015, *lying)])
    before = scene.object_states()[0].position
    outcome = scene.execute_grasp(np.array([0.5, 0.007, before[2] + 0.014, 0.0, 0.0], dtype=np.float32))
    assert not outcome.success and not outcome.sealed and not outcome.refused
    moved = np.linalg.norm(scene.object_states()[0].position - before)
    assert moved > 0.003, f"the cylinder rolled only {moved * 1e3:.1f} mm"
