"""The simulated D415: one offscreen render per grasp decision, then a stereo depth model.

`SimCamera.capture()` renders colour and depth in a single OpenGL pass (plus one depth-only pass
with transparent objects hidden, when there are any), and `D415DepthModel` turns the ideal depth
into what an active-stereo sensor returns: disparity noise (so depth noise grows with z^2),
1 mm quantisation, invalid pixels (0) at depth edges and in stereo occlusion shadows, and on
transparent surfaces either no depth or the depth of what lies behind.
"""

from __future__ import annotations

import atexit
import os
import weakref
from dataclasses import dataclass, replace

import numpy as np

from lerobot_uncgrasp.cell.spec import CameraSpec
from lerobot_uncgrasp.sim.models.objects import OPAQUE_VISUAL_GROUP, TRANSPARENT_VISUAL_GROUP

os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402  (MUJOCO_GL must be set before the import picks a GL backend)

ARENA_VISUAL_GROUP = 1


def scale_intrinsics(camera: CameraSpec, width: int, height: int) -> CameraSpec:
    """The same camera at another resolution (pinhole intrinsics scaled, pose kept)."""
    if width < 8 or height < 8:
        raise ValueError(f"Camera resolution too small: {width}x{height}")
    sx, sy = width / camera.width, height / camera.height
    return replace(
        camera, width=int(width), height=int(height), fx=camera.fx * sx, fy=camera.fy * sy,
        cx=(camera.cx + 0.5) * sx - 0.5, cy=(camera.cy + 0.5) * sy - 0.5,
    )


@dataclass
class D415DepthModel:
    """Active-stereo depth errors (defaults after the D415 datasheet: 55 mm baseline, ~0.08 px
    subpixel RMS, 1 mm depth unit)."""

    baseline: float = 0.055  # metres between the two IR imagers (along the camera x axis)
    subpixel_rms: float = 0.08  # disparity noise, in pixels of the 1280-wide native imager
    native_width: int = 1280
    depth_unit: float = 0.001  # metres per z16 count
    edge_jump: float = 0.012  # a neighbour this much nearer or farther makes a pixel invalid
    dropout: float = 0.002  # random invalid pixels elsewhere
    transparent_alpha_opaque: float = 0.8  # at or above this alpha a surface behaves as opaque
    transparent_missing: float = 0.55  # share of see-through pixels with no depth (others: what lies behind)
    # False: an ablation, a camera that sees clear objects as opaque ones (docs/results/failure_memory measured
    # what the see-through depth costs every policy).
    see_through: bool = True

    def apply(
        self,
        depth: np.ndarray,
        camera: CameraSpec,
        rng: np.random.Generator,
        behind: np.ndarray | None = None,
        alpha: np.ndarray | None = None,
    ) -> np.ndarray:
        """Sensor depth (h, w) float32 metres, 0 = invalid, from ideal depth (h, w).

        behind: ideal depth with transparent objects hidden; alpha: (h, w) opacity of the
        transparent surface seen at each pixel (1 where opaque).
        """
        f32 = np.float32
        z = depth.astype(f32)  # a copy
        invalid = ~np.isfinite(z) | (z <= 0)
        z_edges = z  # the depth field whose discontinuities break stereo matching
        if self.see_through and behind is not None and alpha is not None:
            behind = behind.astype(f32)
            see_through = (alpha < self.transparent_alpha_opaque) & (behind > z + 1e-3)
            # A semi-transparent surface sometimes gives texture to match; a clear one never does.
            p_surface = np.clip((alpha - 0.4) / (self.transparent_alpha_opaque - 0.4), 0.0, 1.0) * 0.6
            draw = rng.random(size=z.shape, dtype=f32)
            to_surface = draw < p_surface
            to_missing = (~to_surface) & (draw < p_surface + (1 - p_surface) * self.transparent_missing)
            z_edges = np.where(see_through, behind, z)
            z = np.where(see_through & ~to_surface & ~to_missing, behind, z)
            invalid |= see_through & to_missing
        # Disparity noise at the native resolution, scaled to this image.
        f_native = f32(camera.fx * self.native_width / camera.width * self.baseline)
        disparity = f_native / np.maximum(z, f32(1e-6))
        disparity += rng.standard_normal(size=z.shape, dtype=f32) * f32(self.subpixel_rms)
        z_noisy = f_native / np.maximum(disparity, f32(1e-6))
        # Invalid at depth discontinuities, on the far side (the matcher fails across them).
        jump = np.zeros_like(invalid)
        dzx = np.diff(z_edges, axis=1)  # z[:, j+1] - z[:, j]
        dzy = np.diff(z_edges, axis=0)
        jump[:, 1:] |= dzx > self.edge_jump
        jump[:, :-1] |= -dzx > self.edge_jump
        jump[1:, :] |= dzy > self.edge_jump
        jump[:-1, :] |= -dzy > self.edge_jump
        invalid |= jump | self._occlusion_shadow(z_edges, camera)
        if self.dropout > 0:
            invalid |= rng.random(size=z.shape, dtype=f32) < self.dropout
        z_noisy = np.round(z_noisy / f32(self.depth_unit)) * f32(self.depth_unit)
        invalid |= (z_noisy < camera.depth_min) | (z_noisy > camera.depth_max)
        z_noisy[invalid] = 0.0
        return z_noisy

    def _occlusion_shadow(self, z: np.ndarray, camera: CameraSpec) -> np.ndarray:
        """Pixels the second imager (at +baseline along x) cannot see: a nearer point k pixels to
        the right whose disparity exceeds this one's by at least k hides them. Points out of the
        sensor's range are invalid anyway and count as the farthest valid depth."""
        zc = np.clip(z, camera.depth_min, camera.depth_max)
        in_range = (z >= camera.depth_min) & (z <= camera.depth_max)
        if not np.any(in_range):
            return np.zeros(z.shape, dtype=bool)
        zc[~in_range] = zc[in_range].max()
        disp = np.float32(camera.fx * self.baseline) / zc
        shadow = np.zeros(z.shape, dtype=bool)
        max_shift = int(np.ceil(disp.max() - disp.min()))
        for k in range(1, min(max_shift, z.shape[1] - 1) + 1):
            shadow[:, :-k] |= disp[:, k:] - disp[:, :-k] >= k
        return shadow


class SimCamera:
    """Offscreen RGB-D rendering of one MuJoCo camera (EGL), sized to `camera`."""

    def __init__(self, camera: CameraSpec, camera_name: str = "d415"):
        self.camera = camera
        self.camera_name = camera_name
        self._gl = mujoco.GLContext(camera.width, camera.height)
        self._gl.make_current()
        self._model = None
        self._ctx = None
        # Free the GL objects at interpreter exit too, before EGL's own exit hook (registered when
        # the first context was made) terminates the display under them.
        atexit.register(_close_if_alive, weakref.ref(self))
        self._scene = None
        self._viewport = mujoco.MjrRect(0, 0, camera.width, camera.height)
        self._rgb = np.zeros((camera.height, camera.width, 3), dtype=np.uint8)
        self._zbuf = np.zeros((camera.height, camera.width), dtype=np.float32)

    def bind(self, model: mujoco.MjModel) -> None:
        """Upload a (new) model's meshes and textures; call after every scene rebuild."""
        self._gl.make_current()
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.camera.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.camera.height)
        model.vis.quality.offsamples = 0  # no multisampling: exact per-pixel depth (a resolve would blend edges)
        if self._ctx is not None:
            self._ctx.free()
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_name)
        if self._cam.fixedcamid < 0:
            raise ValueError(f"The model has no camera named {self.camera_name!r}")
        self._model = model
        extent = model.stat.extent
        self._near, self._far = model.vis.map.znear * extent, model.vis.map.zfar * extent

    def render(self, data: mujoco.MjData, groups: tuple[int, ...], with_color: bool = True):
        """(color (h, w, 3) uint8 or None, ideal depth (h, w) float64 metres) seeing only `groups`.

        MuJoCo does not write the depth of transparent geoms: this depth sees through them."""
        if self._model is None:
            raise RuntimeError("SimCamera.bind(model) must be called before render()")
        self._gl.make_current()
        opt = mujoco.MjvOption()
        opt.geomgroup[:] = 0
        for g in groups:
            opt.geomgroup[g] = 1
        opt.sitegroup[:] = 0
        mujoco.mjv_updateScene(self._model, data, opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._viewport, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb if with_color else None, self._zbuf, self._viewport, self._ctx)
        return (np.flipud(self._rgb).copy() if with_color else None), self._linear_depth()

    def render_geom_ids(self, data: mujoco.MjData, groups: tuple[int, ...], with_depth: bool = False):
        """(h, w) int32 id of the geom seen at each pixel (-1 for none), seeing only `groups`.

        Segmentation draws every geom opaque, so with `with_depth` it also returns the depth of
        the nearest surface including transparent ones (the colour pass does not write their depth)."""
        self._gl.make_current()
        opt = mujoco.MjvOption()
        opt.geomgroup[:] = 0
        for g in groups:
            opt.geomgroup[g] = 1
        opt.sitegroup[:] = 0
        mujoco.mjv_updateScene(self._model, data, opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            mujoco.mjr_render(self._viewport, self._scene, self._ctx)
            mujoco.mjr_readPixels(self._rgb, self._zbuf if with_depth else None, self._viewport, self._ctx)
        finally:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
            self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        rgb = np.flipud(self._rgb).astype(np.int64)
        segid = rgb[..., 0] + rgb[..., 1] * 256 + rgb[..., 2] * 65536  # 0 = background, else scene geom + 1
        lut = np.full(self._scene.ngeom + 2, -1, dtype=np.int32)
        for i in range(self._scene.ngeom):
            g = self._scene.geoms[i]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and 0 <= g.segid < self._scene.ngeom + 1:
                lut[g.segid + 1] = g.objid
        ids = lut[np.clip(segid, 0, len(lut) - 1)]
        if not with_depth:
            return ids
        return ids, self._linear_depth()

    def _linear_depth(self) -> np.ndarray:
        zbuf = np.flipud(self._zbuf).astype(np.float64)
        # OpenGL depth buffer -> metric distance along the optical axis (as mujoco.Renderer does).
        depth = self._near / (1.0 - zbuf * (1.0 - self._near / self._far))
        depth[zbuf >= 1.0] = 0.0
        return depth

    def close(self) -> None:
        ctx, gl = self._ctx, self._gl
        self._ctx = self._gl = None
        if ctx is not None:
            ctx.free()
        if gl is not None:
            gl.free()


def _close_if_alive(ref) -> None:
    camera = ref()
    if camera is not None:
        camera.close()


ALL_VISUAL_GROUPS = (ARENA_VISUAL_GROUP, OPAQUE_VISUAL_GROUP, TRANSPARENT_VISUAL_GROUP)
OPAQUE_GROUPS = (ARENA_VISUAL_GROUP, OPAQUE_VISUAL_GROUP)
EMPTY_BIN_GROUPS = (ARENA_VISUAL_GROUP,)
