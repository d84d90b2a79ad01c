"""The scripted oracle: grasps from ground-truth object poses, the upper reference of every curve.

It lists the flat faces of the objects still in the bin (box faces, cylinder caps, the faces of
composite blocks; the top point of curved and mesh bodies), keeps those whose outward normal is
within the cup's tilt limit, and approaches the best one along its normal: the highest face the
seal test (same rays as the real attempt) accepts and whose hold the vacuum carries statically.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from lerobot_uncgrasp.cell.workspace import angles_from_normals
from lerobot_uncgrasp.sim.suction import COLLISION_GROUP


def _face_candidates(model, data, geom: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre, outward normal) of the flat faces of one collision geom, in world coordinates."""
    t = model.geom_type[geom]
    pos, R, size = data.geom_xpos[geom], data.geom_xmat[geom].reshape(3, 3), model.geom_size[geom]
    out = []
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        for k in range(3):
            i, j = [a for a in range(3) if a != k]
            for s in (1.0, -1.0):
                n = s * R[:, k]
                centre = pos + n * size[k]
                out.append((centre, n))
                # Off-centre points too, in case the centre is covered or next to a neighbour.
                for di, dj in ((0.4, 0.0), (-0.4, 0.0), (0.0, 0.4), (0.0, -0.4)):
                    out.append((centre + di * size[i] * R[:, i] + dj * size[j] * R[:, j], n))
    elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        for s in (1.0, -1.0):
            n = s * R[:, 2]
            out.append((pos + n * size[1], n))
    return out


def _top_point(model, data, body: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Highest point of a curved body under a vertical ray through its centre of mass, with the
    normal estimated from four neighbouring rays."""
    groups = np.zeros(6, dtype=np.uint8)
    groups[COLLISION_GROUP] = 1
    geomid = np.array([-1], dtype=np.int32)
    down = np.array([0.0, 0.0, -1.0])

    def hit(xy):
        o = np.array([xy[0], xy[1], data.xipos[body][2] + 0.5])
        d = mujoco.mj_ray(model, data, o, down, groups, 1, -1, geomid)
        return (o + d * down) if d >= 0 and model.geom_bodyid[geomid[0]] == body else None

    c = data.xipos[body][:2]
    p = hit(c)
    if p is None:
        return None
    e = 0.004
    px, mx, py, my = hit(c + [e, 0]), hit(c - [e, 0]), hit(c + [0, e]), hit(c - [0, e])
    if any(q is None for q in (px, mx, py, my)):
        return p, np.array([0.0, 0.0, 1.0])
    n = np.cross(px - mx, py - my)
    n /= np.linalg.norm(n)
    return p, n if n[2] > 0 else -n


def oracle_action(sim, return_all: bool = False):
    """Best grasp (x, y, z, alpha, beta) float32 (5,) in the base frame for a `BinScene`.

    Returns NaNs (which the scene refuses) when no object is left. With `return_all`, also the
    scored candidate list [(score, action, seal)] for inspection.
    """
    m, d = sim.model, sim.data
    cos_max = math.cos(sim.cell.max_tilt)
    candidates = []
    for state in sim.object_states():
        b = state.body_id
        faces = []
        for g in np.flatnonzero((m.geom_bodyid == b) & (m.geom_group == COLLISION_GROUP)):
            faces += _face_candidates(m, d, int(g))
        if not any(n[2] >= cos_max for _, n in faces):
            top = _top_point(m, d, b)
            faces = [top] if top is not None else []
        for centre, n in faces:
            if n[2] < cos_max:
                continue
            alpha, beta = angles_from_normals(n)
            p = sim.frame.to_base(centre)
            action = np.array([p[0], p[1], p[2], alpha, beta], dtype=np.float64)
            if sim.check_action(action) is not None:
                continue
            seal = sim.predict_seal(action)
            static_ok = False
            if seal.sealed and seal.body_id == b:
                static_ok = _holds_statically(sim, state, seal)
            score = (2.0 if seal.sealed and seal.body_id == b else 0.0) + (1.0 if static_ok else 0.0) + p[2] + 0.1 * n[2]
            candidates.append((score, action.astype(np.float32), seal))
    candidates.sort(key=lambda c: -c[0])
    if not candidates:
        best = np.full(5, np.nan, dtype=np.float32)
    elif candidates[0][2].sealed:
        best = candidates[0][1]
    else:
        # Nothing seals from here: try one of the highest faces (drawn from the scene's generator,
        # so runs stay reproducible); a failed press can shift the pile.
        best = candidates[int(sim.rng.integers(min(5, len(candidates))))][1]
    return (best, candidates) if return_all else best


def _holds_statically(sim, state, seal) -> bool:
    """Weight and its moment about the seal centre against the vacuum's capacity."""
    p = sim.suction
    weight = state.mass * 9.81
    arm = sim.frame.to_world(state.com) - seal.center
    lever = np.linalg.norm(arm[:2])  # gravity is vertical: only the horizontal offset makes a moment
    normal = seal.normal
    tension = weight * max(0.0, normal[2])
    return (tension + weight * lever / p.radius) < 0.8 * p.max_force
