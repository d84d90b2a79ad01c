"""`BinScene`: the simulated cell without any gym wrapper.

It builds the scene from the robosuite models (arena, objects, suction cup), drops 5-17 objects
into the bin and lets them settle, renders the D415, and executes one grasp primitive per call:

    pre-grasp above the point along the approach axis -> straight approach until contact or the
    depth limit -> vacuum on (seal test) -> lift -> hold -> success if still held, then the object
    is carried out of the bin and removed.

`mode="floating"` drives the cup alone on a mocap body; `mode="arm"` (see `arm.py`) drives the
Panda with robosuite's OSC controller. Both use the same seal and hold physics (`suction.py`).
All poses in the public API are in the robot base frame (`frames.BaseFrame`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco  # the package __init__ has set MUJOCO_GL=egl before this import
import numpy as np

from lerobot_uncgrasp.cell.grasp import GraspCommand, GraspOutcome
from lerobot_uncgrasp.cell.spec import CameraSpec, CellSpec, load_cell
from lerobot_uncgrasp.cell.workspace import WorkspaceGrid, approach_from_angles, tilt_of
from lerobot_uncgrasp.perception import TopDownMaps, project_to_grid
from lerobot_uncgrasp.sim.camera import (
    ALL_VISUAL_GROUPS,
    EMPTY_BIN_GROUPS,
    D415DepthModel,
    SimCamera,
    scale_intrinsics,
)
from lerobot_uncgrasp.sim.frames import BaseFrame
from lerobot_uncgrasp.sim.models.objects import TRANSPARENT_VISUAL_GROUP, ObjectSpec, sample_object_specs
from lerobot_uncgrasp.sim.suction import SealResult, SuctionParams, evaluate_seal, is_static_body

MODES = ("floating", "arm")


@dataclass
class SceneConfig:
    """How the twin builds, renders and grasps. Lengths in metres, times in seconds."""

    mode: str = "floating"
    object_set: str = "regular"
    num_objects: tuple[int, int] = (10, 17)  # drawn uniformly in [lo, hi] when reset() gets none
    camera_width: int | None = None  # None: the cell's D415 resolution
    camera_height: int | None = None
    map_height: int | None = None  # None: the cell's grid
    map_width: int | None = None
    timestep: float = 0.002
    settle_time: float = 1.5
    settle_after_grasp: float = 0.4
    approach_standoff: float = 0.12  # pre-grasp distance along the approach axis
    approach_overshoot: float = 0.025  # depth limit beyond the commanded point
    # Where no seal forms, the cup goes on pressing this far past the first touch, as the real
    # primitive does (robot.json's contact_push): the push that shifts objects after a failed grasp.
    contact_push: float = 0.01
    approach_speed: float = 0.15
    lift_speed: float = 0.3  # mean speed of the (cosine-profiled) lift
    depth_model: D415DepthModel = field(default_factory=D415DepthModel)
    suction: SuctionParams | None = None  # None: from the cell's cup description

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        lo, hi = self.num_objects
        if not 1 <= lo <= hi:
            raise ValueError(f"num_objects must be a range 1 <= lo <= hi, got {self.num_objects}")
        for name in ("camera_width", "camera_height", "map_height", "map_width"):
            value = getattr(self, name)
            if value is not None and value < 1:  # 0 would silently mean "the cell's default"
                raise ValueError(f"{name} must be a positive size or None (the cell's), got {value}")


@dataclass
class ObjectState:
    """Ground truth for one object, in the base frame."""

    name: str
    spec: ObjectSpec
    body_id: int
    position: np.ndarray  # (3,) body origin
    quaternion: np.ndarray  # (4,) w, x, y, z
    com: np.ndarray  # (3,) centre of mass
    mass: float
    removed: bool


class BinScene:
    """The suction cell twin. See the module docstring; `reset()` must be called first."""

    def __init__(self, config: SceneConfig | None = None, cell: CellSpec | str | None = None):
        self.config = config or SceneConfig()
        self.cell = cell if isinstance(cell, CellSpec) else load_cell(cell) if cell else load_cell()
        c = self.config
        cam = self.cell.camera
        if c.camera_width or c.camera_height:
            cam = scale_intrinsics(cam, c.camera_width or cam.width, c.camera_height or cam.height)
        self.camera: CameraSpec = cam
        g = self.cell.grid
        self.grid: WorkspaceGrid = g.resized(c.map_height or g.height, c.map_width or g.width)
        self.frame = BaseFrame()
        self.suction = c.suction or SuctionParams(
            diameter=self.cell.cup_diameter, bellows_length=self.cell.cup_bellows_length,
            vacuum_pressure_kpa=self.cell.vacuum_pressure_kpa,
        )
        self._sim_camera = SimCamera(self.camera)
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.specs: list[ObjectSpec] = []
        self.names: list[str] = []
        self.removed: list[bool] = []
        self.present: list[bool] = []  # in the bin once the scene settled (what clearing counts)
        self.picked: list[bool] = []  # carried out by a held grasp
        self.rng = np.random.default_rng()
        self.last_frame: tuple[np.ndarray, np.ndarray] | None = None
        self.last_maps: TopDownMaps | None = None
        self._empty_maps: TopDownMaps | None = None
        self._driver = None
        # Arm mode: the robosuite task, built once by sim.arm and reused by every reset.
        self.arm_task = None

    # ------------------------------------------------------------------ scene
    def reset(
        self,
        seed: int | None = None,
        object_set: str | None = None,
        num_objects: int | None = None,
        specs: list[ObjectSpec] | None = None,
        poses: list[tuple[float, ...]] | None = None,
        sensor_seed: int | None = None,
    ) -> None:
        """A new scene: draw objects, drop them into the bin, settle. Same seed, same scene.

        `specs` replaces the random draw with given objects; `poses` (x, y, z, qw, qx, qy, qz in
        the base frame, one per spec) places them instead of dropping them at random. `sensor_seed`
        gives the settled scene a fresh stream of camera noise (the same bin seen by another noise
        draw: an evaluation repeat); None goes on with the stream the scene was drawn from.
        """
        self.rng = np.random.default_rng(seed)
        object_set = object_set or self.config.object_set
        if specs is None:
            if num_objects is None:
                lo, hi = self.config.num_objects
                num_objects = int(self.rng.integers(lo, hi + 1))
            specs = sample_object_specs(self.rng, object_set, int(num_objects))
        if poses is not None and len(poses) != len(specs):
            raise ValueError(f"Got {len(poses)} poses for {len(specs)} objects")
        self.specs = list(specs)
        self.names = [f"obj{i}" for i in range(len(self.specs))]
        self.removed = [False] * len(self.specs)
        self.picked = [False] * len(self.specs)
        self._build()
        self._drop_and_settle(poses)
        self.present = [not r for r in self.removed]
        if sensor_seed is not None:
            self.rng = np.random.default_rng([int(sensor_seed), 0 if seed is None else int(seed)])
        self.last_frame, self.last_maps = None, None

    def _build(self) -> None:
        from lerobot_uncgrasp.sim.assembly import assemble

        if self._driver is not None and self.config.mode == "floating":
            self._driver.close()
        self.model, self.data, self._driver, self._object_bodies, self._seals = assemble(self)
        self._cup_body = self._driver.cup_body
        self._sim_camera.bind(self.model)
        m = self.model
        self._cup_geoms = np.flatnonzero(np.isin(m.geom_bodyid, self._driver.cup_bodies) & (m.geom_contype > 0))
        self._cup_contype = m.geom_contype[self._cup_geoms].copy()
        self._cup_conaffinity = m.geom_conaffinity[self._cup_geoms].copy()
        self._qadr = [int(self.model.jnt_qposadr[self.model.body_jntadr[b]]) for b in self._object_bodies]
        self._vadr = [int(self.model.jnt_dofadr[self.model.body_jntadr[b]]) for b in self._object_bodies]
        self._obj_geoms = [np.flatnonzero(self.model.geom_bodyid == b) for b in self._object_bodies]
        self._transparent_geoms = {
            int(g): float(self.model.geom_rgba[g, 3])
            for geoms in self._obj_geoms for g in geoms if self.model.geom_group[g] == TRANSPARENT_VISUAL_GROUP
        }

    def _drop_and_settle(self, poses=None) -> None:
        m, d = self.model, self.data
        lx, ly = (s / 2 for s in self.cell.bin_inner_size)
        cx, cy, _ = self.cell.bin_center
        z = 0.03
        # Drop in layers: objects of one layer do not overlap, the next layer starts above it.
        layer: list[tuple[float, float, float]] = []
        layer_z, layer_top = 0.0, 0.0
        for i, spec in enumerate(self.specs):
            if poses is not None:
                pose = np.asarray(poses[i], dtype=np.float64)
                d.qpos[self._qadr[i]:self._qadr[i] + 3] = self.frame.to_world(pose[:3])
                d.qpos[self._qadr[i] + 3:self._qadr[i] + 7] = pose[3:7] / np.linalg.norm(pose[3:7])
                z = max(z, float(pose[2]))
                continue
            r = spec.bounding_radius
            m_xy = min(r, min(lx, ly) - 0.005)
            for _ in range(30):
                x = self.rng.uniform(-lx + m_xy, lx - m_xy)
                y = self.rng.uniform(-ly + m_xy, ly - m_xy)
                if all(np.hypot(x - ox, y - oy) > r + orad for ox, oy, orad in layer):
                    break
            else:
                layer, layer_z = [], layer_top + 0.005
            if not layer:
                layer_z = max(layer_z, 0.0)
            layer.append((x, y, r))
            zi = layer_z + r + 0.005
            layer_top = max(layer_top, zi + r)
            z = max(z, zi)
            q = self._drop_orientation(spec)
            d.qpos[self._qadr[i]:self._qadr[i] + 3] = self.frame.to_world([cx + x, cy + y, zi])
            d.qpos[self._qadr[i] + 3:self._qadr[i] + 7] = q
        mujoco.mj_forward(m, d)
        self._settle(self.config.settle_time + z / 2.0, min_time=0.3 + math.sqrt(2 * z / 9.81))
        if poses is None:
            self._redrop_fallen()
        # Whatever fell out of the bin does not count.
        for i in range(len(self.specs)):
            if not self._in_bin(i):
                self._remove(i)

    def _redrop_fallen(self, rounds: int = 2) -> None:
        """Objects that bounced out of the bin while settling are dropped again onto the pile (as a
        person filling a bin would put them back), so a bin of n objects holds n where it can."""
        m, d = self.model, self.data
        lx, ly = (s / 2 for s in self.cell.bin_inner_size)
        cx, cy, _ = self.cell.bin_center
        for _ in range(rounds):
            fallen = [i for i in range(len(self.specs)) if not self._in_bin(i) or self._sunk_into_cell(i)]
            if not fallen:
                return
            inside = [i for i in range(len(self.specs)) if i not in fallen]
            top = max([float(self.frame.to_base(d.xpos[self._object_bodies[i]])[2]) + self.specs[i].bounding_radius
                       for i in inside], default=0.0)
            for i in fallen:
                r = min(self.specs[i].bounding_radius, min(lx, ly) - 0.005)
                x, y = self.rng.uniform(-lx + r, lx - r), self.rng.uniform(-ly + r, ly - r)
                top += r
                d.qpos[self._qadr[i]:self._qadr[i] + 3] = self.frame.to_world([cx + x, cy + y, top + 0.005])
                d.qvel[self._vadr[i]:self._vadr[i] + 6] = 0.0
                top += r
            mujoco.mj_forward(m, d)
            self._settle(self.config.settle_time, min_time=0.3 + math.sqrt(2 * top / 9.81))

    def _sunk_into_cell(self, i: int, depth: float = 0.004) -> bool:
        """True if object i penetrates the tray or stand by more than `depth` metres: dropped onto the
        pile, it can be driven into the floor (a capsule falling end first sank 27 mm into it, seed
        910006), where the floor's contact force pins it against every lift."""
        m, d = self.model, self.data
        own = set(self._obj_geoms[i].tolist())
        for k in range(d.ncon):
            c = d.contact[k]
            g1, g2 = int(c.geom1), int(c.geom2)
            if c.dist < -depth and (g1 in own) != (g2 in own):
                other = g2 if g1 in own else g1
                if is_static_body(m, int(m.geom_bodyid[other])):
                    return True
        return False

    def _drop_orientation(self, spec: ObjectSpec) -> np.ndarray:
        """Boxes and cylinders fall roughly face down (as parts tipped from a tote do), with a random
        yaw and a small tilt; everything else falls in a uniformly random orientation."""
        if spec.kind not in ("box", "cylinder", "clear_box", "clear_cylinder"):
            q = self.rng.normal(size=4)
            return q / np.linalg.norm(q)
        faces = 6 if "box" in spec.kind else 2
        face = int(self.rng.integers(faces))
        # Rotations putting each face down: identity, 180 deg about x, +-90 deg about x and y.
        h = math.sqrt(0.5)
        face_q = [(1, 0, 0, 0), (0, 1, 0, 0), (h, h, 0, 0), (h, -h, 0, 0), (h, 0, h, 0), (h, 0, -h, 0)][face]
        yaw = self.rng.uniform(0, 2 * math.pi)
        tilt_axis = self.rng.normal(size=3) * [1, 1, 0]
        tilt_axis /= max(np.linalg.norm(tilt_axis), 1e-9)
        tilt = self.rng.uniform(0, 0.2)
        q = np.zeros(4)
        q_yaw = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
        q_tilt = np.concatenate([[math.cos(tilt / 2)], math.sin(tilt / 2) * tilt_axis])
        tmp = np.zeros(4)
        mujoco.mju_mulQuat(tmp, q_yaw, np.asarray(face_q, dtype=np.float64))
        mujoco.mju_mulQuat(q, q_tilt, tmp)
        return q / np.linalg.norm(q)

    def _settle(self, max_time: float, min_time: float = 0.05, vel_tol: float = 0.02) -> None:
        m = self.model
        steps = int(max_time / m.opt.timestep)
        check = max(1, int(0.05 / m.opt.timestep))
        min_steps = int(min_time / m.opt.timestep)
        for k in range(steps):
            self._driver.step_physics()
            if k >= min_steps and k % check == 0 and self._max_object_speed() < vel_tol:
                break

    def _max_object_speed(self) -> float:
        live = [v for v, gone in zip(self._vadr, self.removed, strict=True) if not gone]
        if not live:
            return 0.0
        idx = np.concatenate([np.arange(v, v + 3) for v in live])
        return float(np.max(np.abs(self.data.qvel[idx])))

    def _in_bin(self, i: int) -> bool:
        p = self.frame.to_base(self.data.xpos[self._object_bodies[i]])
        g = self.grid
        # Up to 15 cm above the wall: a full bin's pile can rise above it.
        return bool(g.x_min <= p[0] <= g.x_max and g.y_min <= p[1] <= g.y_max and -0.02 < p[2] < self.cell.bin_wall_height + 0.15)

    def _remove(self, i: int) -> None:
        """Carry object i out of the cell: park it far away, out of collisions and gravity."""
        m, d = self.model, self.data
        self.removed[i] = True
        b = self._object_bodies[i]
        m.geom_contype[self._obj_geoms[i]] = 0
        m.geom_conaffinity[self._obj_geoms[i]] = 0
        m.body_gravcomp[b] = 1.0
        d.qpos[self._qadr[i]:self._qadr[i] + 3] = [3.0 + 0.3 * i, 3.0, 0.5]
        d.qvel[self._vadr[i]:self._vadr[i] + 6] = 0.0
        mujoco.mj_forward(m, d)

    @property
    def objects_total(self) -> int:
        """Objects in the bin once the scene settled (those that fell out while settling never count)."""
        return sum(self.present)

    @property
    def objects_remaining(self) -> int:
        return sum(not r for r in self.removed)

    @property
    def objects_picked(self) -> int:
        """Objects carried out by held grasps (knocked out of the bin does not count)."""
        return sum(self.picked)

    def objects_by_class(self, which: str = "present") -> dict[str, int]:
        """Count per object class (`ObjectSpec.object_class`) of the objects "present" after settling,
        "remaining" in the bin or "picked"."""
        flags = {"present": self.present, "remaining": [p and not r for p, r in zip(self.present, self.removed, strict=True)],
                 "picked": self.picked}
        if which not in flags:
            raise ValueError(f"which must be one of {sorted(flags)}, got {which!r}")
        counts: dict[str, int] = {}
        for spec, flag in zip(self.specs, flags[which], strict=True):
            if flag:
                counts[spec.object_class] = counts.get(spec.object_class, 0) + 1
        return counts

    def target_object(self, action) -> str | None:
        """The object (name) the cup's axis meets first for `action` (ground truth), None for the bin
        or an invalid action: whom an attempt was aimed at, for per-class results."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (5,) or not np.all(np.isfinite(a)):
            return None
        from lerobot_uncgrasp.sim.suction import cast_ray

        self._driver.clear_view()
        dist, geom = cast_ray(self.model, self.data, self._pregrasp(a), self._axis(a))
        return self.object_name_of_body(int(self.model.geom_bodyid[geom])) if dist >= 0 else None

    def object_class_of(self, name: str | None) -> str | None:
        return None if name is None else self.specs[self.names.index(name)].object_class

    def object_states(self, include_removed: bool = False) -> list[ObjectState]:
        """Ground-truth poses (base frame), for the oracle and for tests."""
        out = []
        for i, (name, spec, b) in enumerate(zip(self.names, self.specs, self._object_bodies, strict=True)):
            if self.removed[i] and not include_removed:
                continue
            out.append(ObjectState(
                name=name, spec=spec, body_id=int(b), position=self.frame.to_base(self.data.xpos[b]),
                quaternion=self.data.xquat[b].copy(), com=self.frame.to_base(self.data.xipos[b]),
                mass=float(self.model.body_mass[b]), removed=self.removed[i],
            ))
        return out

    def object_name_of_body(self, body_id: int) -> str | None:
        for name, b in zip(self.names, self._object_bodies, strict=True):
            if b == body_id:
                return name
        return None

    # ------------------------------------------------------------------ sensing
    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """One D415 frame: color (h, w, 3) uint8 and sensor depth (h, w) float32 metres (0 = invalid)."""
        self._require_scene()
        self._driver.clear_view()
        # The colour pass sees through transparent geoms in depth (MuJoCo does not write it), so
        # its depth is "what lies behind"; the surfaces themselves come from a segmentation pass.
        color, behind = self._sim_camera.render(self.data, ALL_VISUAL_GROUPS)
        ideal, alpha = behind, None
        live_transparent = [i for i, s in enumerate(self.specs) if s.transparent and not self.removed[i]]
        if live_transparent:
            ids, ideal = self._sim_camera.render_geom_ids(self.data, ALL_VISUAL_GROUPS, with_depth=True)
            alpha = np.ones(ideal.shape)
            for g, a in self._transparent_geoms.items():
                alpha[ids == g] = a
        depth = self.config.depth_model.apply(ideal, self.camera, self.rng, behind=behind, alpha=alpha)
        self.last_frame = (color, depth)
        return color, depth

    def observe(self) -> TopDownMaps:
        """Render once and project through the shared perception path onto the grid."""
        color, depth = self.render()
        self.last_maps = project_to_grid(color, depth, self.camera, self.grid)
        return self.last_maps

    def render_ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """Ideal depth (h, w) metres (no sensor model) and the object body id seen at each pixel
        (-1 for the cell itself), for tests and label checks."""
        self._require_scene()
        self._driver.clear_view()
        geoms, ideal = self._sim_camera.render_geom_ids(self.data, ALL_VISUAL_GROUPS, with_depth=True)
        bodies = np.where(geoms >= 0, self.model.geom_bodyid[np.maximum(geoms, 0)], -1)
        bodies[~np.isin(bodies, self._object_bodies)] = -1
        return ideal, bodies

    def render_empty_bin(self) -> tuple[np.ndarray, np.ndarray]:
        """The same camera seeing only the cell (no objects), through the same depth model.

        Uses a fixed noise seed, so it is the same background for every scene."""
        self._require_scene()
        self._driver.clear_view()
        color, ideal = self._sim_camera.render(self.data, EMPTY_BIN_GROUPS)
        depth = self.config.depth_model.apply(ideal, self.camera, np.random.default_rng(0))
        return color, depth

    def empty_bin_maps(self) -> TopDownMaps:
        """Top-down maps of the empty bin (for background subtraction)."""
        if self._empty_maps is None:  # the cell does not change between scenes
            color, depth = self.render_empty_bin()
            self._empty_maps = project_to_grid(color, depth, self.camera, self.grid)
        return self._empty_maps

    # ------------------------------------------------------------------ grasping
    def check_action(self, action) -> str | None:
        """Why `action` (x, y, z, alpha, beta) must be refused, or None if it may run."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (5,):
            raise ValueError(f"A grasp action is (x, y, z, alpha, beta), got shape {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            return "action is not finite (NaN or inf)"
        x, y, z, alpha, beta = a
        if not self.grid.contains(x, y):
            return f"(x, y) = ({x:.3f}, {y:.3f}) is outside the workspace"
        z_lo, z_hi = self.cell.grasp_z_limits
        if not z_lo - 1e-6 <= z <= z_hi + 1e-6:
            return f"z = {z:.3f} is outside the grasp limits [{z_lo}, {z_hi}]"
        tilt = float(tilt_of(np.float64(alpha), np.float64(beta)))
        if tilt > self.cell.max_tilt + 1e-6:  # float32 actions at the limit pass
            return f"tilt {tilt:.2f} rad exceeds the maximum {self.cell.max_tilt}"
        return self._driver.unreachable_reason(self._pregrasp(a), self._axis(a))

    def _axis(self, a: np.ndarray) -> np.ndarray:
        return np.asarray(approach_from_angles(np.float64(a[3]), np.float64(a[4])), dtype=np.float64)

    def _pregrasp(self, a: np.ndarray) -> np.ndarray:
        """Lip position (world) at the pre-grasp pose."""
        return self.frame.to_world(a[:3]) - self.config.approach_standoff * self._axis(a)

    def predict_seal(self, action) -> SealResult:
        """The seal test for `action` on the scene as it is now, without moving anything."""
        a = np.asarray(action, dtype=np.float64)
        c = self.config
        return evaluate_seal(self.model, self.data, self._pregrasp(a), self._axis(a),
                             c.approach_standoff + c.approach_overshoot, self.suction)

    def execute_grasp(self, action) -> GraspOutcome:
        """Run one grasp primitive; refused actions (see `check_action`) move nothing.

        Returns the cell's `GraspOutcome` (the one outcome type of the project): `success`,
        `refused` / `reason` (the refusal or why it failed: no seal, tore off, ...), and the
        twin-only `object_id` (the object sealed on), `sealed`, `tore_off` and `seal`."""
        self._require_scene()
        reason = self.check_action(action)
        a = np.asarray(action, dtype=np.float64).reshape(5)
        command = GraspCommand(*(float(v) for v in a))
        if reason is not None:
            return GraspOutcome(command=command, executed=False, error=reason)
        c = self.config
        axis, start = self._axis(a), self._pregrasp(a)
        limit = c.approach_standoff + c.approach_overshoot
        driver = self._driver
        collision = driver.move_to_pregrasp(start, axis)
        if collision:
            driver.retreat()
            self._settle(c.settle_after_grasp)
            return GraspOutcome(command=command, executed=True, note=collision)
        first = evaluate_seal(self.model, self.data, start, axis, limit, self.suction)
        travel = limit if math.isnan(first.contact_distance) else first.contact_distance + 0.001
        collision = driver.approach(start, axis, travel)
        # The seal is judged where the lip really is now (objects may have shifted under it).
        lip = driver.lip_position()
        seal = evaluate_seal(self.model, self.data, lip - 0.01 * axis, axis, 0.01 + c.approach_overshoot, self.suction)
        outcome = GraspOutcome(command=command, executed=True, seal=seal, note=collision or seal.reason)
        if not seal.sealed and not collision and not math.isnan(first.contact_distance):
            collision = driver.approach(start, axis, first.contact_distance + c.contact_push)
            outcome.note = collision or seal.reason
        vacuum = None
        if seal.sealed and not collision:
            i = self._object_bodies.index(seal.body_id)
            vacuum = self._seals[i]
            vacuum.attach(self.data, seal.center, axis)
            # The sealed lip is the weld now; its contact with the object would fight the weld.
            self._set_cup_contacts(False)
            outcome.sealed, outcome.object_id = True, self.names[i]
            z0 = float(self.data.xpos[seal.body_id][2])
        held = driver.lift_and_hold(self.cell.lift_height, self.cell.hold_time_s, vacuum)
        if vacuum is not None:
            i = self._object_bodies.index(seal.body_id)
            risen = float(self.data.xpos[seal.body_id][2]) - z0
            if held and risen > 0.5 * self.cell.lift_height:
                outcome.success, outcome.note = True, "held"
                outcome.part_present_after_lift = outcome.part_present_after_transport = True
                vacuum.release(self.data)
                self._remove(i)
                self.picked[i] = True
            elif held:
                vacuum.release(self.data)
                outcome.note = f"object did not come up with the cup (rose {risen * 1e3:.0f} mm: pinned or caught)"
            else:
                vacuum.release(self.data)
                outcome.tore_off = True
                outcome.note = f"tore off during the lift (peak load {vacuum.peak_ratio:.2f} of the vacuum's hold)"
        driver.retreat()
        self._set_cup_contacts(True)
        self._settle(c.settle_after_grasp)
        for i in range(len(self.specs)):
            if not self.removed[i] and not self._in_bin(i):
                self._remove(i)  # knocked out of the bin: gone
        return outcome

    def _set_cup_contacts(self, enabled: bool) -> None:
        geoms = self._cup_geoms
        self.model.geom_contype[geoms] = self._cup_contype if enabled else 0
        self.model.geom_conaffinity[geoms] = self._cup_conaffinity if enabled else 0

    def _require_scene(self) -> None:
        if self.model is None:
            raise RuntimeError("Call BinScene.reset(seed=...) before using the scene")

    def close(self) -> None:
        if self._driver is not None:
            self._driver.close()
            self._driver = None
        task = getattr(self, "arm_task", None)  # None too when __init__ failed before setting it
        if task is not None:
            task.close()
            self.arm_task = None
        if self._sim_camera is not None:
            self._sim_camera.close()
            self._sim_camera = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
