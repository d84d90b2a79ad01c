"""Suction physics shared by both execution modes: does the lip seal, and does the seal hold?

Seal (after the analytic contact model of Dex-Net 3.0): rays along the approach axis from points
of the cup's rim (`mujoco.mj_ray`) find where the lip would touch. The cup seals when every rim
ray lands on the same object within the bellows' compliance, the rim points lie close to a plane
(the lip can only stretch so far), the surface inside the rim does not bulge into the cup, and the
approach axis is close enough to the fitted surface normal.

Hold: a sealed cup is a weld between cup and object, anchored at the seal centre. Each physics
step reads the weld's constraint wrench and compares it with what the vacuum can resist: the
pull-off force `V = vacuum * area * efficiency` against tension plus bending moment over the
rim radius, and friction against shear. Above the limit the weld breaks: the object tears off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

COLLISION_GROUP = 0  # rays see collision geoms only (not visuals, not the cup itself)
_RAY_GROUPS = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
_EQUALITY = mujoco.mjtConstraint.mjCNSTR_EQUALITY


@dataclass
class SuctionParams:
    """The cup and what its seal tolerates. Lengths in metres, angles in radians."""

    diameter: float = 0.03
    bellows_length: float = 0.02
    vacuum_pressure_kpa: float = 60.0
    # The Schmalz SPB1 30 datasheet (sim/README.md, "Seal limits"): pull-off force 30.6 N at -0.6 bar,
    # i.e. 0.72 of the ideal 60 kPa x 7.07 cm^2; lateral force 15.5 N, i.e. 0.51 of the pull-off force;
    # stroke 13 mm; minimum convex workpiece radius 25 mm.
    efficiency: float = 0.72  # share of the ideal vacuum force the lip holds before it pulls off
    friction: float = 0.5  # lip/surface friction against shear (lateral over pull-off force)
    rim_rays: int = 16
    compliance: float = 0.65  # share of the bellows length the lip can stretch over to conform (13 mm stroke)
    # What the bellows conforms to: the datasheet's minimum workpiece radius of 25 mm, as the seal test
    # measures it under the 15 mm rim: a 25 mm sphere's cap rises 5.0 mm into the cup, the rim points on
    # a 25 mm cylinder lie within 2.57 mm of their plane.
    planarity_tol: float = 0.0026  # rim points' largest distance from their best-fit plane
    max_bulge: float = 0.005  # how far the surface inside the rim may rise into the cup
    max_seal_angle: float = math.radians(22.0)  # approach axis vs. surface normal

    @property
    def radius(self) -> float:
        return self.diameter / 2

    @property
    def area(self) -> float:
        return math.pi * self.radius**2

    @property
    def max_force(self) -> float:
        """Pull-off force (N) the vacuum holds."""
        return self.vacuum_pressure_kpa * 1e3 * self.area * self.efficiency


@dataclass
class SealResult:
    """Outcome of the rim-ray seal test (points in world coordinates)."""

    sealed: bool
    reason: str
    contact_distance: float = math.nan  # along the axis from the ray origin to the first touch
    seal_distance: float = math.nan  # along the axis to where the lip conforms (mean rim hit)
    body_id: int = -1
    center: np.ndarray | None = None  # seal centre (mean of the rim hits)
    normal: np.ndarray | None = None  # fitted surface normal, pointing back at the cup
    angle: float = math.nan
    planarity: float = math.nan
    bulge: float = math.nan


def perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to `axis` and to each other."""
    a = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def cast_ray(model, data, origin: np.ndarray, direction: np.ndarray, geomgroup=_RAY_GROUPS) -> tuple[float, int]:
    """Distance along the unit `direction` to the first collision geom (-1 if none) and its id."""
    geomid = np.array([-1], dtype=np.int32)
    dist = mujoco.mj_ray(model, data, origin, direction, geomgroup, 1, -1, geomid)
    return float(dist), int(geomid[0])


def evaluate_seal(model, data, origin: np.ndarray, axis: np.ndarray, max_distance: float, params: SuctionParams) -> SealResult:
    """Seal test for a cup whose lip centre starts at `origin` (world) and moves along unit `axis`
    by at most `max_distance` metres (the approach's depth limit)."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    u, v = perpendicular_basis(axis)
    phis = np.linspace(0.0, 2 * math.pi, params.rim_rays, endpoint=False)
    rim_origins = origin + params.radius * (np.cos(phis)[:, None] * u + np.sin(phis)[:, None] * v)
    hits = [cast_ray(model, data, o, axis) for o in rim_origins]
    center_dist, center_geom = cast_ray(model, data, origin, axis)
    dists = np.array([h[0] for h in hits])
    geoms = np.array([h[1] for h in hits])
    all_d = np.append(dists, center_dist)
    touched = all_d[all_d >= 0]
    if touched.size == 0 or touched.min() > max_distance:
        return SealResult(False, "no contact within the approach depth limit")
    contact = float(touched.min())
    reach = contact + params.compliance * params.bellows_length
    if np.any(dists < 0) or np.any(dists > contact + 0.05):
        return SealResult(False, "rim overhangs the surface (an edge or a gap under the lip)", contact_distance=contact)
    bodies = model.geom_bodyid[geoms]
    center_body = model.geom_bodyid[center_geom] if center_geom >= 0 else -1
    if np.any(bodies != bodies[0]) or center_body != bodies[0]:
        return SealResult(False, "rim overhangs the object (the lip lands on more than one surface)", contact_distance=contact)
    body = int(bodies[0])
    if is_static_body(model, body):
        return SealResult(False, "lip lands on the bin, not on an object", contact_distance=contact)
    pts = rim_origins + dists[:, None] * axis
    centroid = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centroid)
    normal = vt[2]
    if normal @ axis > 0:
        normal = -normal
    planarity = float(np.max(np.abs((pts - centroid) @ normal)))
    angle = float(math.acos(np.clip(-normal @ axis, -1.0, 1.0)))
    center_pt = origin + center_dist * axis
    bulge = float((center_pt - centroid) @ normal)  # > 0: the surface rises into the cup
    seal_distance = float(dists.mean())
    common = dict(contact_distance=contact, seal_distance=seal_distance, body_id=body, center=centroid,
                  normal=normal, angle=angle, planarity=planarity, bulge=bulge)
    if angle > params.max_seal_angle:
        return SealResult(False, f"approach {math.degrees(angle):.0f} deg off the surface normal", **common)
    if np.any(dists > reach):
        return SealResult(False, "rim overhangs the surface (the bellows cannot reach under the whole lip)", **common)
    if planarity > params.planarity_tol:
        return SealResult(False, f"surface under the rim not flat enough ({planarity * 1e3:.1f} mm)", **common)
    if bulge > params.max_bulge:
        return SealResult(False, f"surface bulges {bulge * 1e3:.1f} mm into the cup", **common)
    return SealResult(True, "sealed", **common)


def is_static_body(model, body: int) -> bool:
    """True for bodies that do not move (the bin, the stand, the world)."""
    while body > 0:
        if model.body_jntnum[body] > 0 or model.body_mocapid[body] >= 0:
            return False
        body = model.body_parentid[body]
    return True


@dataclass
class SealLoad:
    tension: float  # N pulling the object off the lip
    shear: float  # N along the lip
    bending: float  # N m tilting the lip
    ratio: float  # load / capacity; > 1 breaks the seal


def load_ratio(params: SuctionParams, force: np.ndarray, torque: np.ndarray, axis: np.ndarray) -> float:
    """Load over capacity of a seal along unit `axis` (into the object) carrying `force` and `torque`
    (on the object, about the seal centre): > 1 breaks it. Tension plus bending over the rim radius,
    or tension plus shear over the lip friction, against the vacuum's pull-off force."""
    fa, ta = float(force @ axis), float(torque @ axis)
    tension = max(0.0, -fa)
    shear = math.sqrt(max(0.0, float(force @ force) - fa * fa))
    bending = math.sqrt(max(0.0, float(torque @ torque) - ta * ta))
    return _capacity_ratio(params, tension, shear, bending)


def _capacity_ratio(params: SuctionParams, tension: float, shear: float, bending: float) -> float:
    return max(tension + bending / params.radius, tension + shear / params.friction) / params.max_force


def predicted_lift_load(params: SuctionParams, mass: float, com: np.ndarray, centers: np.ndarray, axes: np.ndarray,
                        lift_acceleration: float, gravity: float = 9.81) -> np.ndarray:
    """`load_ratio` (..,) of seals at `centers` (.., 3) world along unit `axes` (.., 3) holding a free
    object of `mass` whose centre of mass is at `com`, while the cup accelerates it upwards at
    `lift_acceleration` (the peak of the lift): the seal carries the weight and its moment."""
    centers, axes = np.asarray(centers, dtype=np.float64), np.asarray(axes, dtype=np.float64)
    weight = mass * (gravity + lift_acceleration)
    r = np.asarray(com, dtype=np.float64) - centers
    # force (0, 0, W) on the object; torque about the seal centre (r x (0, 0, -W)) balanced by the seal
    torque = weight * np.stack([-r[..., 1], r[..., 0], np.zeros_like(r[..., 0])], -1)
    fa = weight * axes[..., 2]
    ta = np.einsum("...k,...k->...", torque, axes)
    tension = np.maximum(0.0, -fa)
    shear = np.sqrt(np.maximum(0.0, weight**2 - fa**2))
    bending = np.sqrt(np.maximum(0.0, np.einsum("...k,...k->...", torque, torque) - ta**2))
    return np.maximum(tension + bending / params.radius, tension + shear / params.friction) / params.max_force


class VacuumSeal:
    """The weld equality `eq_id` between the cup body and an object, as a vacuum seal."""

    def __init__(self, model, eq_id: int, cup_body: int, params: SuctionParams, smoothing_s: float = 0.01):
        self.model, self.eq_id, self.cup_body, self.params = model, eq_id, cup_body, params
        self._alpha = min(1.0, model.opt.timestep / smoothing_s)
        self._ratio = 0.0
        self.peak_ratio = 0.0
        self.axis = np.array([0.0, 0.0, -1.0])
        self._object_body = int(model.eq_obj2id[eq_id])

    def attach(self, data, center_world: np.ndarray, axis_world: np.ndarray) -> None:
        """Switch the vacuum on: weld the object (body2) to the cup (body1) where they are now,
        anchored at the seal centre so the constraint wrench is the wrench on the lip."""
        m, e = self.model, self.eq_id
        b1, b2 = m.eq_obj1id[e], m.eq_obj2id[e]
        R1, R2 = data.xmat[b1].reshape(3, 3), data.xmat[b2].reshape(3, 3)
        anchor_in_obj = R2.T @ (center_world - data.xpos[b2])
        q1_inv = np.zeros(4)
        mujoco.mju_negQuat(q1_inv, data.xquat[b1])
        rel_quat = np.zeros(4)
        mujoco.mju_mulQuat(rel_quat, q1_inv, data.xquat[b2])
        m.eq_data[e, 0:3] = anchor_in_obj
        m.eq_data[e, 3:6] = R1.T @ (center_world - data.xpos[b1])
        m.eq_data[e, 6:10] = rel_quat
        m.eq_data[e, 10] = 1.0
        data.eq_active[e] = 1
        self.axis = np.asarray(axis_world, dtype=np.float64) / np.linalg.norm(axis_world)
        self._ratio = 0.0
        self.peak_ratio = 0.0

    def release(self, data) -> None:
        data.eq_active[self.eq_id] = 0

    @property
    def object_body(self) -> int:
        return self._object_body

    def load(self, data) -> SealLoad:
        """The wrench the weld applies at the seal centre, against the vacuum's capacity.

        Called at every physics step, so it sticks to a few small dot products."""
        e = self.eq_id
        # Equality rows come first in MuJoCo's constraint order; with the vacuum the only active
        # equality they are rows 0-5 (checked), else search for them.
        if data.nefc >= 6 and data.efc_id[0] == e and data.efc_id[5] == e and data.efc_type[0] == _EQUALITY:
            f = data.efc_force[:6]
        else:
            rows = np.flatnonzero((data.efc_type == _EQUALITY) & (data.efc_id == e))
            if rows.size < 6:
                return SealLoad(0.0, 0.0, 0.0, 0.0)
            f = data.efc_force[rows[:6]]
        force = -f[:3]  # on the object, world frame
        # Rotational rows act on half the quaternion error and are expressed in body2's frame.
        torque = data.xmat[self.object_body].reshape(3, 3) @ (0.5 * f[3:6])
        a = self.axis
        fa, ta = float(force @ a), float(torque @ a)
        tension = max(0.0, -fa)
        shear = math.sqrt(max(0.0, float(force @ force) - fa * fa))
        bending = math.sqrt(max(0.0, float(torque @ torque) - ta * ta))
        return SealLoad(tension, shear, bending, _capacity_ratio(self.params, tension, shear, bending))

    def holds(self, data) -> bool:
        """Update with this step's load (low-passed over a few ms against contact spikes)."""
        if not data.eq_active[self.eq_id]:
            return False
        r = self.load(data).ratio
        self._ratio += self._alpha * (r - self._ratio)
        self.peak_ratio = max(self.peak_ratio, self._ratio)
        if self._ratio > 1.0:
            self.release(data)
            return False
        return True
