"""Assemble the floating-cup task from the robosuite models, and the mocap driver of the cup.

(`arm.py` assembles the same arena and objects around robosuite's Panda instead.)
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from robosuite.models import MujocoWorldBase
from robosuite.utils.mjcf_utils import array_to_string, new_body, new_element

from lerobot_uncgrasp.sim.models import BinArena, SuctionCupGripper, build_object
from lerobot_uncgrasp.sim.suction import VacuumSeal

PARK_WORLD = (-1.0, 0.0, 2.0)  # where the floating cup waits, out of the camera's view


def quat_z_to(axis: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the shortest rotation taking +z onto `axis`."""
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    w = 1.0 + a[2]
    if w < 1e-9:
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.array([w, -a[1], a[0], 0.0])  # (1 + z.a, z x a)
    return q / np.linalg.norm(q)


def set_physics_options(world, timestep: float) -> None:
    """Pyramidal friction cones: 1.5x faster than robosuite's elliptic default with 17 objects, and
    the suction hold (a weld) does not depend on the cone model."""
    option = world.root.find("option")
    option.set("timestep", str(timestep))
    option.set("cone", "pyramidal")
    option.set("impratio", "1")


def add_objects_and_seals(world, scene, cup_root: str) -> list[str]:
    """Add the scene's objects to `world` and one inactive weld (the vacuum) per object."""
    roots = []
    equality = world.root.find("equality")
    if equality is None:
        equality = new_element("equality", name=None)
        world.root.append(equality)
    for name, spec in zip(scene.names, scene.specs, strict=True):
        obj = build_object(spec, name)
        world.merge_assets(obj)
        body = obj.get_obj()
        world.worldbody.append(body)
        roots.append(obj.root_body)
        weld = new_element("weld", name=f"vacuum_{name}", body1=cup_root, body2=obj.root_body, active="false",
                           solref="0.01 1")
        equality.append(weld)
    return roots


def assemble(scene):
    """Build the floating-mode MjModel; returns (model, data, driver, object bodies, vacuum seals)."""
    if scene.config.mode == "arm":
        from lerobot_uncgrasp.sim.arm import assemble_arm

        return assemble_arm(scene)
    world = MujocoWorldBase()
    set_physics_options(world, scene.config.timestep)
    world.merge(BinArena(scene.cell, scene.camera, scene.frame))
    cup = SuctionCupGripper(diameter=scene.suction.diameter, bellows_length=scene.suction.bellows_length,
                            vacuum_pressure_kpa=scene.suction.vacuum_pressure_kpa)
    mocap = new_body(name="cup_mocap", pos=array_to_string(PARK_WORLD), mocap=True)
    world.worldbody.append(mocap)
    world.merge(cup, merge_body="cup_mocap")
    roots = add_objects_and_seals(world, scene, cup.root_body_name)
    model = mujoco.MjModel.from_xml_string(world.get_xml())
    data = mujoco.MjData(model)
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, r) for r in roots]
    cup_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, cup.root_body_name)
    seals = [VacuumSeal(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"vacuum_{n}"), cup_body, scene.suction)
             for n in scene.names]
    driver = FloatingCupDriver(scene, model, data, cup, cup_body)
    return model, data, driver, bodies, seals


def _descends_from(model, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False


class FloatingCupDriver:
    """The cup alone on a mocap body: teleports through free space, moves with physics near contact."""

    def __init__(self, scene, model, data, cup: SuctionCupGripper, cup_body: int):
        self.scene, self.model, self.data = scene, model, data
        self.cup_body = cup_body
        self.cup_bodies = [b for b in range(model.nbody) if _descends_from(model, b, cup_body)]
        self.cup_length = cup.length
        self.mocap = int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "cup_mocap")])
        self._eef = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, cup.correct_naming("eef"))
        self._axis = np.array([0.0, 0.0, -1.0])
        self.timing = {"physics_steps": 0}

    def _place(self, lip_world: np.ndarray, axis: np.ndarray) -> None:
        self.data.mocap_pos[self.mocap] = lip_world - self.cup_length * axis
        self.data.mocap_quat[self.mocap] = quat_z_to(axis)

    def _step(self) -> None:
        mujoco.mj_step(self.model, self.data)
        self.timing["physics_steps"] += 1

    def step_physics(self) -> None:
        """One physics step with the cup where it is (what settling uses)."""
        self._step()

    def clear_view(self) -> None:
        self.data.mocap_pos[self.mocap] = PARK_WORLD
        mujoco.mj_forward(self.model, self.data)

    def unreachable_reason(self, pregrasp_lip: np.ndarray, axis: np.ndarray) -> str | None:
        return None  # the floating cup reaches every pose inside the workspace limits

    def move_to_pregrasp(self, lip_world: np.ndarray, axis: np.ndarray) -> str | None:
        self._axis = np.asarray(axis, dtype=np.float64)
        self._place(lip_world, self._axis)
        mujoco.mj_forward(self.model, self.data)
        return None

    def approach(self, start: np.ndarray, axis: np.ndarray, travel: float) -> str | None:
        """Free space up to 2 cm before the first touch, then a straight move with physics."""
        slow = min(0.02, travel)
        self._place(start + (travel - slow) * axis, axis)
        mujoco.mj_forward(self.model, self.data)
        dt = self.model.opt.timestep
        n = max(1, math.ceil(slow / self.scene.config.approach_speed / dt))
        for k in range(1, n + 1):
            self._place(start + (travel - slow + slow * k / n) * axis, axis)
            self._step()
        return None

    def lip_position(self) -> np.ndarray:
        return self.data.xpos[self._eef].copy()

    def lift_and_hold(self, lift_height: float, hold_time: float, vacuum: VacuumSeal | None) -> bool:
        dt = self.model.opt.timestep
        start = self.data.mocap_pos[self.mocap].copy()
        n_lift = max(1, math.ceil(lift_height / self.scene.config.lift_speed / dt))
        held = vacuum is not None
        for k in range(1, n_lift + 1):
            # A smooth (cosine) velocity profile, as an arm's trajectory would be: no jerk at the start.
            s = 0.5 * (1.0 - math.cos(math.pi * k / n_lift))
            self.data.mocap_pos[self.mocap] = start + [0.0, 0.0, lift_height * s]
            self._step()
            if held:
                held = vacuum.holds(self.data)
        for _ in range(int(round(hold_time / dt))):
            self._step()
            if held:
                held = vacuum.holds(self.data)
        return held

    def retreat(self) -> None:
        self.clear_view()

    def close(self) -> None:
        pass
