"""`arm` mode: the same cell around robosuite's Panda, driven by robosuite's OSC controller.

The robosuite task (`SuctionBinPickingTask`) combines the Panda with the suction-cup gripper, the
bin arena and the scene's objects; `ArmDriver` runs the grasp primitive through the OSC pose
controller (absolute targets in the robot base frame), one controller update per control step
and one MuJoCo step per physics step, so the vacuum is checked at every physics step exactly as
in floating mode. Any contact of an arm link with the cell or an object fails the attempt.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from robosuite.controllers import load_composite_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import new_element
from scipy.spatial.transform import Rotation

from lerobot_uncgrasp.sim.frames import STAND_HEIGHT
from lerobot_uncgrasp.sim.models import BinArena, build_object
from lerobot_uncgrasp.sim.suction import VacuumSeal

PANDA_MOUNT_HEIGHT = 0.912  # robosuite's Panda: robot0_base sits this far above the mount's bottom
SHOULDER = np.array([0.0, 0.0, 0.333])  # Panda joint-2 axis in the base frame
REACH = 0.80  # shoulder -> wrist centre distance the Panda reaches with margin (max ~0.855 m)
WRIST_TO_FLANGE = 0.107
# A joint configuration that keeps the arm out of the camera's view (swung to +y, folded up).
CLEAR_QPOS = np.array([1.57, -0.6, 0.0, -2.4, 0.0, 1.9, 0.785])
CONTROL_FREQ = 20
GOAL_SUBSTEPS = 5  # the interpolated OSC goal is refreshed every this many physics steps (100 Hz)
TORQUE_SUBSTEPS = 5  # OSC torques are recomputed every this many physics steps (100 Hz; robosuite: 500)


def _cup_gripper_factory(scene):
    """robosuite builds grippers by name with `idn` only: bind the cell's cup parameters."""
    from lerobot_uncgrasp.sim.models.suction_cup import SuctionCupGripper

    p = scene.suction

    class CellSuctionCup(SuctionCupGripper):
        def __init__(self, idn=0):
            super().__init__(idn=idn, diameter=p.diameter, bellows_length=p.bellows_length,
                             vacuum_pressure_kpa=p.vacuum_pressure_kpa)

    return CellSuctionCup


class SuctionBinPickingTask(ManipulationEnv):
    """robosuite task: Panda + suction cup beside the bin, objects from a `BinScene`."""

    def __init__(self, scene, **kwargs):
        self._scene = scene
        super().__init__(**kwargs)

    def _load_model(self):
        super()._load_model()
        robot = self.robots[0].robot_model
        robot.set_base_xpos([0.0, 0.0, STAND_HEIGHT - PANDA_MOUNT_HEIGHT])
        s = self._scene
        arena = BinArena(s.cell, s.camera, s.frame)
        objects = [build_object(spec, name) for name, spec in zip(s.names, s.specs, strict=True)]
        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot], mujoco_objects=objects)
        option = self.model.root.find("option")
        option.set("cone", "pyramidal")
        option.set("impratio", "1")
        equality = self.model.root.find("equality")
        cup_root = self.robots[0].gripper["right"].root_body_name
        for name, obj in zip(s.names, objects, strict=True):
            equality.append(new_element("weld", name=f"vacuum_{name}", body1=cup_root, body2=obj.root_body,
                                        active="false", solref="0.01 1"))
        self._object_roots = [o.root_body for o in objects]

    def reward(self, action=None):
        return 0.0

    def _check_success(self):
        return False


def assemble_arm(scene):
    """Build (or rebuild) the arm-mode task; returns what `assemble` returns."""
    from robosuite.models.grippers import GRIPPER_MAPPING

    GRIPPER_MAPPING["UncGraspCellSuctionCup"] = _cup_gripper_factory(scene)
    task = scene.arm_task
    if task is None:
        cfg = load_composite_controller_config(controller="BASIC", robot="Panda")
        cfg["body_parts"] = {"right": cfg["body_parts"]["right"]}  # the Panda has one arm, no torso/head/base
        arm = cfg["body_parts"]["right"]
        arm.update(input_type="absolute", input_ref_frame="base", kp=300, damping_ratio=1.0)
        task = SuctionBinPickingTask(
            scene, robots="Panda", gripper_types="UncGraspCellSuctionCup", controller_configs=cfg,
            has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, render_camera=None,
            control_freq=CONTROL_FREQ, horizon=10**9, ignore_done=True, hard_reset=True, initialization_noise=None,
        )
        scene.arm_task = task
    task.reset()
    model, data = task.sim.model._model, task.sim.data._data
    model.opt.timestep = scene.config.timestep
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "robot0_base")
    mujoco.mj_forward(model, data)
    if abs(data.xpos[base][2] - STAND_HEIGHT) > 1e-3:
        raise RuntimeError(f"Panda base at z={data.xpos[base][2]:.3f}, expected the stand top {STAND_HEIGHT}")
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, r) for r in task._object_roots]
    gripper = task.robots[0].gripper["right"]
    cup_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, gripper.root_body_name)
    seals = [VacuumSeal(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"vacuum_{n}"), cup_body, scene.suction)
             for n in scene.names]
    driver = ArmDriver(scene, task, model, data, cup_body, gripper)
    driver.go_clear()
    return model, data, driver, bodies, seals


class ArmDriver:
    """The grasp primitive on the Panda through OSC (absolute pose targets in the base frame)."""

    def __init__(self, scene, task, model, data, cup_body: int, gripper):
        self.scene, self.task, self.model, self.data = scene, task, model, data
        self.robot = task.robots[0]
        self.cup_body = cup_body
        self.cup_bodies = [b for b in range(model.nbody) if _under(model, b, cup_body)]
        self.cup_length = gripper.length
        self._lip_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, gripper.important_sites["grip_site"])
        arm_root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "robot0_base")
        arm_bodies = {b for b in range(model.nbody) if _under(model, b, arm_root)} - set(self.cup_bodies)
        self._arm_geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in arm_bodies and model.geom_contype[g] > 0])
        self._arm_mask = np.zeros(model.ngeom, dtype=bool)
        self._arm_mask[self._arm_geoms] = True
        self._qpos_idx = np.array(self.robot._ref_joint_pos_indexes)
        self._qvel_idx = np.array(self.robot._ref_joint_vel_indexes)
        self._n_sub = int(round(1.0 / CONTROL_FREQ / model.opt.timestep))
        self._hold_action = None
        self._parked = False
        self.timing = {"physics_steps": 0, "control_steps": 0}

    # -- low level
    def _action(self, lip_base: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """OSC absolute target: the grip site (the lip) at `lip_base`, its z axis along `axis`."""
        rotvec = Rotation.from_matrix(frame_z_along(axis)).as_rotvec()
        return np.concatenate([lip_base, rotvec])

    def _set_goal(self, goal: np.ndarray) -> None:
        """A new OSC goal without robosuite's per-policy-step proprioception bookkeeping."""
        controller = self.robot.composite_controller
        controller.update_state()
        controller.set_goal(goal)

    def step_physics(self) -> None:
        """One physics step of the cell (what settling uses). A parked arm is held kinematically at
        its park pose, out of reach of everything, instead of running the controller."""
        if self._parked:
            mujoco.mj_step(self.model, self.data)
            self.data.qpos[self._qpos_idx] = CLEAR_QPOS
            self.data.qvel[self._qvel_idx] = 0.0
        else:
            if self.timing["physics_steps"] % TORQUE_SUBSTEPS == 0:
                self.robot.control(self._hold_action, policy_step=False)
            mujoco.mj_step(self.model, self.data)
        self.timing["physics_steps"] += 1

    def _control_step(self, action: np.ndarray, vacuum: VacuumSeal | None = None, held: bool = False):
        """One control period towards a new OSC goal, then its physics steps; returns (arm contact, held).

        The position goal is interpolated over the period's physics steps (as a trajectory
        generator would), so the arm does not jerk at the control rate."""
        previous = self._hold_action if self._hold_action is not None else action
        self._hold_action = action
        self._parked = False
        self.timing["control_steps"] += 1
        hit = None
        for k in range(self._n_sub):
            if k % GOAL_SUBSTEPS == 0:
                w = min(1.0, (k + GOAL_SUBSTEPS) / self._n_sub)
                goal = np.concatenate([previous[:3] + w * (action[:3] - previous[:3]), action[3:]])
                self._set_goal(goal)
            if k % TORQUE_SUBSTEPS == 0:
                self.robot.control(goal, policy_step=False)
            mujoco.mj_step(self.model, self.data)
            self.timing["physics_steps"] += 1
            if held:
                held = vacuum.holds(self.data)
            if hit is None:
                hit = self._arm_contact()
        return hit, held

    def _arm_contact(self) -> str | None:
        d = self.data
        if d.ncon == 0:
            return None
        g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
        bad = self._arm_mask[g1] ^ self._arm_mask[g2]
        if not np.any(bad):
            return None
        i = int(np.flatnonzero(bad)[0])
        other = g2[i] if self._arm_mask[g1[i]] else g1[i]
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, self.model.geom_bodyid[other])
        return f"arm collided with {name}"

    def lip_position(self) -> np.ndarray:
        return self.data.site_xpos[self._lip_site].copy()

    def _move(self, goal_world: np.ndarray, axis: np.ndarray, speed: float, settle_tol: float = 0.004,
              max_extra_steps: int = 20) -> str | None:
        """Straight-line Cartesian move of the lip to `goal_world` at `speed`, then wait to converge."""
        frame = self.scene.frame
        start = self.lip_position()
        dist = float(np.linalg.norm(goal_world - start))
        n = max(1, math.ceil(dist / speed * CONTROL_FREQ))
        for k in range(1, n + 1):
            target = start + (goal_world - start) * (0.5 - 0.5 * math.cos(math.pi * k / n))
            hit, _ = self._control_step(self._action(frame.to_base(target), axis))
            if hit:
                return hit
        for _ in range(max_extra_steps):
            if np.linalg.norm(self.lip_position() - goal_world) < settle_tol:
                return None
            hit, _ = self._control_step(self._action(frame.to_base(goal_world), axis))
            if hit:
                return hit
        if np.linalg.norm(self.lip_position() - goal_world) > 4 * settle_tol:
            return "arm did not reach its target (joint limits or singularity)"
        return None

    # -- the primitive (same interface as FloatingCupDriver)
    def go_clear(self) -> None:
        """Park the arm out of the camera's view (a reset of the joints, not a simulated motion)."""
        self.data.qpos[self._qpos_idx] = CLEAR_QPOS
        self.data.qvel[self._qvel_idx] = 0.0
        self.data.ctrl[:] = 0.0
        self._parked = True
        mujoco.mj_forward(self.model, self.data)
        self.robot.composite_controller.update_state()
        lip_base = self.scene.frame.to_base(self.lip_position())
        rotvec = Rotation.from_matrix(self.data.site_xmat[self._lip_site].reshape(3, 3)).as_rotvec()
        self._hold_action = np.concatenate([lip_base, rotvec])
        self._set_goal(self._hold_action)

    def clear_view(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    def unreachable_reason(self, pregrasp_lip: np.ndarray, axis: np.ndarray) -> str | None:
        frame = self.scene.frame
        for lip in (pregrasp_lip, pregrasp_lip + self.scene.config.approach_standoff * axis):
            wrist = frame.to_base(lip) - axis * (self.cup_length + WRIST_TO_FLANGE)
            if np.linalg.norm(wrist - SHOULDER) > REACH:
                return f"unreachable: the wrist would be {np.linalg.norm(wrist - SHOULDER):.2f} m from the shoulder (> {REACH})"
        return None

    def move_to_pregrasp(self, lip_world: np.ndarray, axis: np.ndarray) -> str | None:
        # Via a point above the pre-grasp, so the arm comes down into the bin from above.
        above = lip_world + np.array([0.0, 0.0, 0.1])
        hit = self._move(above, axis, speed=0.8, settle_tol=0.02, max_extra_steps=20)
        return hit or self._move(lip_world, axis, speed=0.4, settle_tol=0.004)

    def approach(self, start: np.ndarray, axis: np.ndarray, travel: float) -> str | None:
        """Straight down the approach axis by `travel` (the seal rays found the first touch)."""
        # Fast and converged to 2 cm before the first touch, then slowly onto the surface: the OSC
        # lags laterally on a fast descent (most near the base, where the elbow folds).
        slow = min(0.02, travel)
        hit = self._move(start + (travel - slow) * axis, axis, speed=2 * self.scene.config.approach_speed,
                         settle_tol=0.0015, max_extra_steps=12)
        if hit is None or not hit.startswith("arm collided"):
            hit = self._move(start + travel * axis, axis, speed=0.5 * self.scene.config.approach_speed,
                             settle_tol=0.002, max_extra_steps=4)
        if hit is not None and not hit.startswith("arm collided"):
            hit = None  # the lip stopping short on the surface is what an approach until contact does
        # Stop pressing where the lip is: the vacuum, not the arm, holds the object from here on.
        lip = self.scene.frame.to_base(self.lip_position())
        self._hold_action = np.concatenate([lip, self._hold_action[3:]])
        return hit

    def lift_and_hold(self, lift_height: float, hold_time: float, vacuum: VacuumSeal | None) -> bool:
        frame = self.scene.frame
        start = frame.to_world(self._hold_action[:3])
        rotvec = self._hold_action[3:]  # keep the approach orientation while lifting
        held = vacuum is not None
        n = max(1, math.ceil(lift_height / self.scene.config.lift_speed * CONTROL_FREQ))
        for k in range(1, n + 1):
            s = 0.5 * (1.0 - math.cos(math.pi * k / n))
            target = np.concatenate([frame.to_base(start + [0, 0, lift_height * s]), rotvec])
            _, held = self._control_step(target, vacuum, held)
        for _ in range(int(round(hold_time * CONTROL_FREQ))):
            _, held = self._control_step(self._hold_action, vacuum, held)
        return held

    def retreat(self) -> None:
        self.go_clear()

    def close(self) -> None:
        pass


def frame_z_along(axis: np.ndarray) -> np.ndarray:
    """Rotation matrix whose z column is `axis` and whose x column follows the base x axis as closely
    as possible: a yaw that varies smoothly with the tilt (the shortest-arc rotation flips by up to
    90 deg around straight down, which would make the wrist swing)."""
    z = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.95 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _under(model, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False
