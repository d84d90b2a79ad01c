"""The scripted oracle: the twin's physical limit, the upper reference of every curve.

A dense search over every object still in the bin, scored by the twin's own physics:

1. Surface points: one `mujoco.mj_multiRay` call casts a ray from high above the bin to every cell
   of a `spacing` grid over the workspace: the ground-truth top surface, with the body it belongs to.
2. Cheap screen: at each surface point the 16 rim points of a vertical cup (grid cells at the cup
   radius) must lie on the same object; their best-fit plane gives the surface normal, how flat the
   rim is and how far the surface bulges into the cup. Points the seal test would certainly reject
   are dropped; the rest are ranked by the load their hold would carry at the peak of the lift.
3. Full prediction: for the best `points_per_object` points of every object (spread over its
   surface, half a cup radius apart; up to `max_points_per_object` while none of them seals) and
   each approach tilt (along the normal, halfway, straight down), the seal test of the real attempt
   (`BinScene.predict_seal`, the same rim rays) and the lift load of the sealed object
   (`suction.predicted_lift_load`, the same capacity as the vacuum's hold during the attempt).
4. Choice: the most likely hold: a predicted hold before a seal that is not one, then a predicted seal whose load is lowest and whose planarity, bulge
   and angle keep a margin to the seal limits (objects shift as the lip touches them), preferring
   objects with nothing resting on them and the top of the pile. When nothing is predicted to seal, one of the
   best-screened points is pressed (drawn from the scene's generator, so runs stay reproducible):
   a failed press shifts the pile.

`oracle_action(scene, return_all=True)` also returns every scored `OracleCandidate`, so the
prediction of the chosen grasp can be checked against its outcome (the calibration in
docs/results/twin/report.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lerobot_uncgrasp.cell.workspace import angles_from_normals
from lerobot_uncgrasp.sim.suction import COLLISION_GROUP, SealResult, SuctionParams, predicted_lift_load

_GROUPS = np.zeros(6, dtype=np.uint8)
_GROUPS[COLLISION_GROUP] = 1
TILT_FRACTIONS = (1.0, 0.5, 0.0)  # approach tilts tried per point, as a share of the surface normal's tilt


@dataclass
class OracleCandidate:
    """One scored grasp: `load` is the predicted lift load over the vacuum's capacity (inf without a seal)."""

    action: np.ndarray  # (5,) float32
    object_name: str
    seal: SealResult
    load: float
    resting_on_it: int  # live objects whose weight rests on the target (they would ride along or pin it)
    height: float  # of the grasp point above the bin floor [m]
    params: SuctionParams | None = None  # the seal limits the prediction was made with

    @property
    def predicted_hold(self) -> bool:
        return self.seal.sealed and self.load < 1.0 and self.resting_on_it == 0

    @property
    def seal_margin(self) -> float:
        """How close the predicted seal is to the seal test's limits: the largest of planarity, bulge
        and angle over their tolerances (0 on a plane met square, 1 at a limit). Objects shift
        under the lip as it touches, so a seal near a limit may be lost by the time the vacuum is on."""
        s, p = self.seal, self.params
        if not s.sealed or p is None:
            return math.inf
        return max(s.planarity / p.planarity_tol, max(s.bulge, 0.0) / p.max_bulge, s.angle / p.max_seal_angle)

    @property
    def score(self) -> float:
        if not self.seal.sealed:
            return -math.inf
        # Lowest load first; an object under another may come up with it on top or be pinned; a
        # seal with margin to the seal limits before one near them (a touch can shift the object).
        margin_penalty = 0.5 * max(0.0, self.seal_margin - 0.5)
        return -self.load - 0.5 * self.resting_on_it + 0.5 * self.height - margin_penalty


def lift_acceleration(sim) -> float:
    """Peak upward acceleration of the twin's cosine-profiled lift [m/s^2]."""
    h = sim.cell.lift_height
    return math.pi**2 * sim.config.lift_speed**2 / (2 * h)


def _surface(sim, spacing: float):
    """Ground-truth top surface on a grid over the workspace: points (H, W, 3) world, body ids (H, W) (-1: none)."""
    g = sim.grid
    xs = np.arange(g.x_min + spacing / 2, g.x_max, spacing)
    ys = np.arange(g.y_min + spacing / 2, g.y_max, spacing)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    base = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    target = sim.frame.to_world(base)
    origin = np.array([*target.mean(axis=0)[:2], target[0, 2] + 2.0])
    vec = target - origin
    vec /= np.linalg.norm(vec, axis=1, keepdims=True)
    n = len(vec)
    geomid = np.full(n, -1, dtype=np.int32)
    dist = np.full(n, -1.0)
    mujoco.mj_multiRay(sim.model, sim.data, origin, vec.reshape(-1), _GROUPS, 1, -1, geomid, dist, n, 5.0)
    body = np.where(geomid >= 0, sim.model.geom_bodyid[np.maximum(geomid, 0)], -1)
    points = origin + np.where(dist[:, None] >= 0, dist[:, None], np.nan) * vec
    return points.reshape(*X.shape, 3), body.reshape(X.shape)


def _ring_offsets(radius_cells: float, n: int = 16) -> np.ndarray:
    phi = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return np.unique(np.round(np.stack([radius_cells * np.cos(phi), radius_cells * np.sin(phi)], 1)).astype(int), axis=0)


def _screen(sim, points: np.ndarray, body: np.ndarray, spacing: float):
    """Per surface point: the rim's normal, flatness and bulge on the grid, for rim-covered points.

    Returns indices (N, 2), normals (N, 3) world (n_z > 0), planarity (N,), bulge (N,)."""
    H, W = body.shape
    # A rim half a cell inside the cup's: rounding to the grid must not reject a face the cup fits on.
    offs = _ring_offsets(sim.suction.radius / spacing - 0.5)
    r = int(np.abs(offs).max())
    pad_body = np.pad(body, r, constant_values=-2)
    pad_pts = np.pad(points, ((r, r), (r, r), (0, 0)), constant_values=np.nan)
    same = body >= 0
    ring = []
    for di, dj in offs:
        sb = pad_body[r + di:r + di + H, r + dj:r + dj + W]
        same &= sb == body
        ring.append(pad_pts[r + di:r + di + H, r + dj:r + dj + W])
    idx = np.argwhere(same)
    if idx.size == 0:
        return idx, np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    rim = np.stack([p[idx[:, 0], idx[:, 1]] for p in ring], 1)  # (N, R, 3)
    centroid = rim.mean(axis=1)
    d = rim - centroid[:, None]
    _, vecs = np.linalg.eigh(np.einsum("nri,nrj->nij", d, d))  # ascending: the plane's normal first
    normal = vecs[:, :, 0]
    normal *= np.where(normal[:, 2] < 0, -1.0, 1.0)[:, None]
    planarity = np.abs(np.einsum("nrk,nk->nr", rim - centroid[:, None], normal)).max(axis=1)
    bulge = np.einsum("nk,nk->n", points[idx[:, 0], idx[:, 1]] - centroid, normal)
    return idx, normal, planarity, bulge


def _resting_on(sim, live_bodies: set[int]) -> dict[int, int]:
    """How many live objects rest on each live object (touch it with their centre of mass above its own)."""
    m, d = sim.model, sim.data
    on: dict[int, set[int]] = {b: set() for b in live_bodies}
    for k in range(d.ncon):
        c = d.contact[k]
        b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
        if b1 in live_bodies and b2 in live_bodies and b1 != b2:
            lower, upper = (b1, b2) if d.xipos[b1][2] < d.xipos[b2][2] else (b2, b1)
            on[lower].add(upper)
    return {b: len(s) for b, s in on.items()}


def _tilted(normal: np.ndarray, fraction: float, max_tilt: float) -> np.ndarray:
    """A unit outward direction `fraction` of the way from straight up to `normal`, within `max_tilt`."""
    tilt = math.acos(float(np.clip(normal[2], -1.0, 1.0)))
    target = min(tilt * fraction, max_tilt - 1e-3)
    horiz = normal[:2]
    norm = float(np.linalg.norm(horiz))
    if norm < 1e-9 or target <= 0:
        return np.array([0.0, 0.0, 1.0])
    return np.array([*(math.sin(target) * horiz / norm), math.cos(target)])


def oracle_candidates(sim, spacing: float = 0.004, points_per_object: int = 3, tilts: tuple[float, ...] = TILT_FRACTIONS,
                      enough: int = 3, max_points_per_object: int = 12) -> tuple[list[OracleCandidate], list[OracleCandidate]]:
    """(fully predicted candidates, screened points not fully predicted) for a `BinScene`.

    Objects are predicted in the order of their best screened point; the search stops once `enough`
    objects have a sure hold (a predicted seal under half the vacuum's capacity), so the cost stays
    bounded in a full bin. See the module docstring."""
    params = sim.suction
    states = {s.body_id: s for s in sim.object_states()}
    if not states:
        return [], []
    points, body = _surface(sim, spacing)
    idx, normal, planarity, bulge = _screen(sim, points, body, spacing)
    bodies = body[idx[:, 0], idx[:, 1]] if idx.size else np.zeros(0, dtype=int)
    centres = points[idx[:, 0], idx[:, 1]] if idx.size else np.zeros((0, 3))
    # Certain rejections: a rim far from flat, a bulge the bellows cannot take, a surface steeper
    # than the cup can tilt plus what the seal tolerates (margins: the grid is coarse).
    reach = math.cos(sim.cell.max_tilt + params.max_seal_angle)
    keep = (planarity <= 1.5 * params.planarity_tol) & (bulge <= 1.3 * params.max_bulge) & (normal[:, 2] >= reach)
    accel = lift_acceleration(sim)
    resting = _resting_on(sim, set(states))
    per_object = []
    for b, state in states.items():
        sel = np.flatnonzero(keep & (bodies == b))
        if sel.size == 0:
            continue
        com = sim.frame.to_world(state.com)
        loads = predicted_lift_load(params, state.mass, com, centres[sel], -normal[sel], accel)
        rank = loads + 0.2 * planarity[sel] / params.planarity_tol
        order = np.argsort(rank, kind="stable")
        priority = float(rank[order[0]]) + 0.5 * resting[b] - 0.5 * float(sim.frame.to_base(centres[sel[order[0]]])[2])
        per_object.append((priority, b, state, com, sel[order]))
    per_object.sort(key=lambda t: t[0])
    full, screened = [], []
    sure = 0
    for _, b, state, com, order in per_object:
        if sure >= enough:
            screened += [_candidate(sim, centres[i], normal[i], state, _UNPREDICTED, math.inf, resting[b]) for i in order[:2]]
            continue
        chosen: list[int] = []
        for i in order:  # the best points, at least half a cup radius apart
            if all(np.linalg.norm(centres[i] - centres[j]) >= 0.5 * params.radius for j in chosen):
                chosen.append(int(i))
                if len(chosen) >= max_points_per_object:
                    break
        screened += [_candidate(sim, centres[i], normal[i], state, _UNPREDICTED, math.inf, resting[b])
                     for i in order[:2 * points_per_object] if int(i) not in chosen]
        object_sure = object_sealed = False
        for n_tried, i in enumerate(chosen):
            # The best `points_per_object` points, and further ones while none of them seals: the
            # best-loaded points of an L block lie in its inner corner, where the lip overhangs.
            if n_tried >= points_per_object and object_sealed:
                break
            centre = _centred(points, body, idx[i], b, spacing, params.radius)
            for fraction in tilts:
                n = _tilted(normal[i], fraction, sim.cell.max_tilt)
                alpha, beta = angles_from_normals(n)
                p = sim.frame.to_base(centre)
                action = np.array([p[0], p[1], p[2], alpha, beta], dtype=np.float64)
                if sim.check_action(action) is not None:
                    continue
                seal = sim.predict_seal(action)
                load = math.inf
                if seal.sealed and seal.body_id == b:
                    load = float(predicted_lift_load(params, state.mass, com, seal.center, -n, accel))
                elif seal.sealed:
                    seal = SealResult(False, "the lip seals on another object", body_id=seal.body_id)
                full.append(_candidate(sim, centres[i], n, state, seal, load, resting[b], action))
                object_sealed |= seal.sealed
                if load < 0.5 and full[-1].seal_margin <= 0.5:
                    object_sure = True
                    break  # a sure hold: other tilts of this point cannot do much better
            if object_sure:
                break
        sure += object_sure and resting[b] == 0
    return full, screened


def _centred(points: np.ndarray, body: np.ndarray, cell: np.ndarray, b: int, spacing: float, radius: float) -> np.ndarray:
    """The surface point nearest the mean of the object's points within 1.3 cup radii of `cell`:
    next to an edge the mean moves away from it, centring the lip on a face barely wider than the cup."""
    r = int(math.ceil(1.3 * radius / spacing))
    i0, j0 = max(0, cell[0] - r), max(0, cell[1] - r)
    win_b = body[i0:cell[0] + r + 1, j0:cell[1] + r + 1]
    win_p = points[i0:cell[0] + r + 1, j0:cell[1] + r + 1]
    here = points[cell[0], cell[1]]
    near = (win_b == b) & (np.linalg.norm(win_p[..., :2] - here[:2], axis=-1) <= 1.3 * radius)
    pts = win_p[near]
    mean = pts.mean(axis=0)
    return pts[int(np.argmin(np.linalg.norm(pts[:, :2] - mean[:2], axis=1)))]


_UNPREDICTED = SealResult(False, "screened only (not predicted)")


def _candidate(sim, centre, n, state, seal, load, resting, action=None) -> OracleCandidate:
    if action is None:
        alpha, beta = angles_from_normals(_tilted(n, 1.0, sim.cell.max_tilt))
        p = sim.frame.to_base(centre)
        action = np.array([p[0], p[1], p[2], alpha, beta])
    return OracleCandidate(np.asarray(action, dtype=np.float32), state.name, seal, float(load), int(resting),
                           float(action[2]), sim.suction)


def oracle_action(sim, return_all: bool = False):
    """Best grasp (x, y, z, alpha, beta) float32 (5,) in the base frame for a `BinScene`.

    Returns NaNs (which the scene refuses) when no object is left. With `return_all`, also the
    chosen `OracleCandidate` (None without one) and every candidate, best first.
    """
    full, screened = oracle_candidates(sim)
    # A predicted hold before any seal that is not one (a load over capacity, an object pinned by
    # another): the score alone traded a pinned object's low load against a free one's higher load.
    full.sort(key=lambda c: (not c.predicted_hold, -c.score))
    chosen = None
    if full and full[0].seal.sealed:
        chosen = full[0]
    else:
        # Nothing is predicted to seal: press one of the best-screened points (a failed press can
        # shift the pile so that something seals next time).
        pool = (full + screened)[:5]
        if pool:
            chosen = pool[int(sim.rng.integers(len(pool)))]
    best = chosen.action if chosen is not None else np.full(5, np.nan, dtype=np.float32)
    return (best, chosen, full + screened) if return_all else best
