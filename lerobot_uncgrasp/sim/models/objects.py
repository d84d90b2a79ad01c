"""The object sets of the paper, as robosuite objects.

*regular*: opaque boxes and cylinders of varied sizes, colours and textures.
*hard*: household-sized objects a 30 mm bellows cup can hold in principle, each hard for the reason
the paper names: transparent and semi-transparent boxes and cylinders (the depth camera sees none of
them, or what lies behind), curved objects (balls, capsules, robosuite's bottle and lemon meshes: the
bellows seals on them, a normal-spread label scores them low), irregular, off-centre-heavy shapes
(L/T blocks whose arms differ in density: a flat face far from the centre of mass tears off).
`OBJECT_CLASSES` names the class of every kind; sizes, weights and the seal limits they respect are
in `sim/README.md`.

An `ObjectSpec` is plain data (drawn from a seeded generator), so a scene is reproducible and
can be logged; `build_object` turns it into a robosuite `MujocoObject`.
Geom groups: 0 = collision (robosuite's default), 2 = opaque visual, 3 = transparent visual.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np
from robosuite.models.objects import (
    BallObject,
    BottleObject,
    BoxObject,
    CapsuleObject,
    CompositeObject,
    CylinderObject,
    LemonObject,
)
from robosuite.utils.mjcf_utils import CustomMaterial

OPAQUE_VISUAL_GROUP = 2
TRANSPARENT_VISUAL_GROUP = 3
REGULAR_KINDS = ("box", "cylinder")
# The class of every kind, for per-class results (the paper's reasons an object is hard).
OBJECT_CLASSES = {
    "box": "regular", "cylinder": "regular",
    "clear_box": "transparent", "clear_cylinder": "transparent",
    "ball": "curved", "capsule": "curved", "bottle": "curved", "lemon": "curved",
    "l_block": "irregular", "t_block": "irregular",
}
CLASS_NAMES = ("regular", "transparent", "curved", "irregular")
# robosuite's lemon mesh (40 x 40 x 68 mm) scaled to a large household lemon (about 56 x 56 x 95 mm), so
# that its side is as round as the cup's minimum workpiece radius (25 mm) or flatter.
LEMON_SCALE = 1.4
# The smallest radius of every curved surface the hard set offers the cup: just above the Schmalz SPB1 30's
# minimum convex workpiece radius of 25 mm (sim/README.md, "Seal limits").
MIN_CURVED_RADIUS = 0.0255
HARD_KINDS = ("clear_box", "clear_cylinder", "ball", "capsule", "bottle", "l_block", "t_block", "lemon")
TRANSPARENT_KINDS = ("clear_box", "clear_cylinder")
# "transparent": the hard class that the D415's depth misses and the heuristic labels therefore fail on.
OBJECT_SETS = {"regular": REGULAR_KINDS, "hard": HARD_KINDS, "mixed": REGULAR_KINDS + HARD_KINDS,
               "transparent": TRANSPARENT_KINDS}
TEXTURES = ("WoodLight", "WoodRed", "WoodBlue", "PlasterCream", "Ceramic", "Clay", "FeltGray", "Brass")


@dataclass(frozen=True)
class ObjectSpec:
    """One object: `kind`, `size` (half-extents in metres, meaning per kind), colour, density [kg/m^3].

    `rgba[3] < 1` marks a transparent or semi-transparent object (the depth model reads it).
    L/T blocks carry `heavy_ratio`: their second arm is this many times denser than the first (a
    tool's head on its handle), so their centre of mass lies off the middle of their flat faces.
    """

    kind: str
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    density: float
    friction: float = 0.9
    texture: str | None = None
    heavy_ratio: float = 1.0

    @property
    def object_class(self) -> str:
        return OBJECT_CLASSES[self.kind]

    @property
    def transparent(self) -> bool:
        return self.rgba[3] < 0.999

    @property
    def bounding_radius(self) -> float:
        """Radius of a sphere around the object (for collision-free drop placement)."""
        k, sz = self.kind, self.size
        if k == "ball":
            return float(sz[0])
        if k in ("cylinder", "clear_cylinder"):
            return float(np.hypot(sz[0], sz[1]))
        if k == "capsule":
            return float(sz[0] + sz[1])
        if k in ("l_block", "t_block"):
            return float(np.hypot(sz[0] * 1.6, sz[2]))
        return float(np.linalg.norm(sz))


def _colour(rng: np.random.Generator, alpha: float = 1.0) -> tuple[float, float, float, float]:
    r, g, b = colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(0.35, 0.95), rng.uniform(0.35, 0.95))
    return (float(r), float(g), float(b), float(alpha))


def sample_object_spec(rng: np.random.Generator, kind: str) -> ObjectSpec:
    """Draw the size, colour, density and texture of one object of `kind`."""
    u = rng.uniform
    # Regular objects expose faces at least 36 mm wide, so a 30 mm cup fits on every face.
    if kind == "box":
        size = (u(0.02, 0.045), u(0.02, 0.04), u(0.018, 0.03))
        return ObjectSpec(kind, size, _colour(rng), u(150, 700), texture=str(rng.choice(TEXTURES)) if u() < 0.4 else None)
    if kind == "cylinder":
        # Squat (they mostly rest on a cap) and at least 40 mm long with a radius >= 25 mm, so even
        # a cylinder resting on its side offers the cup a surface it can seal on.
        radius = u(0.025, 0.035)
        size = (radius, u(0.02, max(0.022, 0.7 * radius)))  # radius, half-height
        return ObjectSpec(kind, size, _colour(rng), u(150, 700), texture=str(rng.choice(TEXTURES)) if u() < 0.4 else None)
    if kind == "clear_box":
        # Food boxes and cases; every face at least 34 mm wide, so the cup fits on whichever is up.
        size = (u(0.02, 0.045), u(0.02, 0.04), u(0.017, 0.03))
        alpha = 0.2 if u() < 0.6 else u(0.5, 0.75)
        return ObjectSpec(kind, size, (0.85, 0.9, 0.95, alpha), u(200, 500), friction=0.6)
    if kind == "clear_cylinder":
        # Jars and glasses: a cap at least 51 mm across, and lying down a side the bellows conforms to.
        size = (u(MIN_CURVED_RADIUS, 0.035), u(0.02, 0.045))
        alpha = 0.2 if u() < 0.6 else u(0.5, 0.75)
        return ObjectSpec(kind, size, (0.85, 0.92, 0.95, alpha), u(200, 500), friction=0.6)
    # Curved objects are no rounder than the cup's minimum workpiece radius (suction.py), and most are
    # close to it, where the seal needs the approach along the surface normal: a ball from an apricot
    # to an orange, capsules like a roll of tape or a deodorant stick on its side.
    if kind == "ball":
        return ObjectSpec(kind, (u(MIN_CURVED_RADIUS, 0.04),), _colour(rng), u(100, 400))  # 7-110 g
    if kind == "capsule":  # radius, half-length
        return ObjectSpec(kind, (u(MIN_CURVED_RADIUS, 0.032), u(0.03, 0.06)), _colour(rng), u(150, 500))
    if kind == "bottle":  # robosuite's mesh (a 0.5 l bottle, 55 x 58 x 190 mm), 50-190 g
        return ObjectSpec(kind, (0.028, 0.029, 0.095), _colour(rng), u(100, 400))
    if kind == "lemon":  # robosuite's mesh scaled by LEMON_SCALE, 100-150 g
        half = (0.02 * LEMON_SCALE, 0.02 * LEMON_SCALE, 0.034 * LEMON_SCALE)
        return ObjectSpec(kind, half, (1.0, 0.9, 0.2, 1.0), u(650, 950))
    if kind in ("l_block", "t_block"):
        # Arms 38-50 mm wide, 34-40 mm thick (the cup fits on a block lying on its side too), 8-13 cm
        # long; a plastic handle (200-400 kg/m^3, hollow) and a head 4-12x denser (a tool's metal
        # head): 0.1-1.2 kg, most of it in the head, so a lift far out on the handle tears off.
        arm, width, thick = u(0.04, 0.065), u(0.019, 0.025), u(0.017, 0.02)
        return ObjectSpec(kind, (arm, width, thick), _colour(rng), u(200, 400), heavy_ratio=u(4.0, 12.0))
    raise ValueError(f"Unknown object kind {kind!r}; known: {sorted(set(OBJECT_SETS['mixed']))}")


def sample_object_specs(rng: np.random.Generator, object_set: str, num_objects: int) -> list[ObjectSpec]:
    """`num_objects` specs of `object_set`: "regular" and "mixed" uniformly over their kinds, "hard"
    uniformly over its classes (transparent, curved, irregular), then over the kinds of the class, so
    that each of the paper's reasons is a third of the bin (curved has four kinds, the others two)."""
    if object_set not in OBJECT_SETS:
        raise ValueError(f"Unknown object set {object_set!r}; choose one of {sorted(OBJECT_SETS)}")
    if num_objects < 1:
        raise ValueError(f"num_objects must be at least 1, got {num_objects}")
    kinds = OBJECT_SETS[object_set]
    if object_set != "hard":
        return [sample_object_spec(rng, kinds[int(rng.integers(len(kinds)))]) for _ in range(num_objects)]
    classes = sorted({OBJECT_CLASSES[k] for k in kinds}, key=CLASS_NAMES.index)
    by_class = {c: [k for k in kinds if OBJECT_CLASSES[k] == c] for c in classes}
    specs = []
    for _ in range(num_objects):
        members = by_class[classes[int(rng.integers(len(classes)))]]
        specs.append(sample_object_spec(rng, members[int(rng.integers(len(members)))]))
    return specs


def _material(spec: ObjectSpec, name: str) -> CustomMaterial | None:
    if spec.texture is None:
        return None
    return CustomMaterial(
        texture=spec.texture, tex_name=f"{name}_tex", mat_name=f"{name}_mat",
        tex_attrib={"type": "cube"}, mat_attrib={"texrepeat": "1 1", "specular": "0.2", "shininess": "0.2"},
    )


def _block(spec: ObjectSpec, name: str) -> CompositeObject:
    """An L or T block made of two boxes in one rigid body (flat top faces, off-centre mass)."""
    arm, width, thick = spec.size
    if spec.kind == "l_block":  # two arms meeting at a corner
        sizes = [(arm, width, thick), (width, arm, thick)]
        locs = [(0, 0, 0), (-arm + width, arm - width, 0)]
    else:  # a bar and a stem from its middle
        sizes = [(arm, width, thick), (width, arm * 0.8, thick)]
        locs = [(0, arm * 0.8 - width, 0), (0, -width, 0)]
    locs_arr = np.array(locs, dtype=float)
    half = np.max(np.abs(locs_arr) + np.array(sizes), axis=0)
    return CompositeObject(
        name=name, total_size=list(half), geom_types=["box", "box"], geom_sizes=[list(s) for s in sizes],
        geom_locations=[list(p) for p in locs_arr], geom_names=["a", "b"], rgba=list(spec.rgba),
        density=[spec.density, spec.density * spec.heavy_ratio], geom_frictions=[[spec.friction, 0.005, 0.0001]] * 2, locations_relative_to_center=True,
    )


def _mesh_object(obj, spec: ObjectSpec, scale: float = 1.0):
    """A robosuite mesh object with the spec's density on its collision geoms (robosuite's own are
    a few grams), its meshes scaled by `scale` (the mesh assets are shared by name, so every
    instance of a kind gets the same scale)."""
    if scale != 1.0:
        for mesh in obj.asset.iter("mesh"):
            base = [float(v) for v in (mesh.get("scale") or "1 1 1").split()]
            mesh.set("scale", " ".join(f"{v * scale:.4g}" for v in base))
    for geom in obj.get_obj().iter("geom"):
        if geom.get("group") == "0" or geom.get("contype") != "0":
            geom.set("density", f"{spec.density:.6g}")
    return obj


def build_object(spec: ObjectSpec, name: str):
    """The robosuite object for `spec`, its visual geoms moved to the group the camera model expects."""
    common = dict(name=name, rgba=list(spec.rgba), density=spec.density, friction=[spec.friction, 0.005, 0.0001])
    material = _material(spec, name)
    if spec.kind in ("box", "clear_box"):
        obj = BoxObject(size=list(spec.size), material=material, **common)
    elif spec.kind in ("cylinder", "clear_cylinder"):
        obj = CylinderObject(size=list(spec.size), material=material, **common)
    elif spec.kind == "ball":
        obj = BallObject(size=list(spec.size), **common)
    elif spec.kind == "capsule":
        obj = CapsuleObject(size=list(spec.size), **common)
    elif spec.kind in ("l_block", "t_block"):
        obj = _block(spec, name)
    elif spec.kind == "bottle":
        obj = _mesh_object(BottleObject(name=name), spec)
    elif spec.kind == "lemon":
        obj = _mesh_object(LemonObject(name=name), spec, scale=LEMON_SCALE)
    else:
        raise ValueError(f"Unknown object kind {spec.kind!r}")
    group = TRANSPARENT_VISUAL_GROUP if spec.transparent else OPAQUE_VISUAL_GROUP
    root = obj.get_obj()
    for geom in root.iter("geom"):
        if geom.get("group") == "1":
            geom.set("group", str(group))
            if spec.transparent:
                geom.set("rgba", " ".join(f"{c:.4g}" for c in spec.rgba))
                geom.attrib.pop("material", None)
    return obj
