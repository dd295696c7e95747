"""CPU offscreen rendering of MuJoCo cameras: RGB, metric depth and geom segmentation.

One OpenGL pass per camera gives RGB and depth together (both buffers are read after a single
`mjr_render`); segmentation is a second, flat-coloured pass, rendered only when asked for.
The OpenGL backend is EGL (Mesa's llvmpipe on a CPU-only machine), with OSMesa as the fallback
when no EGL library can be loaded; `MUJOCO_GL=osmesa` forces OSMesa.
"""

from __future__ import annotations

import atexit
import os
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

from zerodex.sim.errors import SimError
from zerodex.sim.gl import gl_backend

#: Geom groups drawn by default: 0 to 2 (MuJoCo's default); groups 3 to 5 hold collision-only geoms.
DEFAULT_GEOM_GROUPS = (0, 1, 2)


@dataclass(frozen=True, eq=False)
class RenderedView:
    """What one camera saw.

    rgb: (H, W, 3) uint8.  depth_m: (H, W) float32 z-depth along the optical axis in metres,
    0 where nothing was hit (or None when not rendered).  geom_ids: (H, W) int32 MuJoCo geom id
    of the surface seen at each pixel, -1 for background (or None when not rendered).
    """

    camera: str
    rgb: np.ndarray | None
    depth_m: np.ndarray | None
    geom_ids: np.ndarray | None


class Renderer:
    """Offscreen renderer bound to one compiled model and image size; reuse it across frames.

    `shadows` and `reflections` are off by default (they cost most of the CPU time); `geom_groups`
    lists the geom groups drawn. Multisampling is switched off on `model` (visual/quality
    offsamples = 0): resolving a multisampled depth buffer mixes surfaces at edges (errors of
    centimetres) and averages segmentation ids into ids of other geoms.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        shadows: bool = False,
        reflections: bool = False,
        geom_groups: tuple[int, ...] = DEFAULT_GEOM_GROUPS,
        max_geom: int = 4000,
    ) -> None:
        if width <= 0 or height <= 0:
            raise SimError(f"render size must be positive, got {width}x{height}")
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise SimError(
                f"render size {width}x{height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (visual/global offwidth, offheight)"
            )
        self.model = model
        self.width = int(width)
        self.height = int(height)
        model.vis.quality.offsamples = 0
        self._gl = _make_gl_context(self.width, self.height)
        self._gl.make_current()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        for g in geom_groups:
            self._option.geomgroup[g] = 1
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(reflections)
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self.shadows = bool(shadows)
        self.reflections = bool(reflections)
        self._rgb_buf = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._depth_buf = np.empty((self.height, self.width), dtype=np.float32)
        _LIVE_RENDERERS.add(self)
        extent = float(model.stat.extent)
        self.near_m = float(model.vis.map.znear) * extent
        self.far_m = float(model.vis.map.zfar) * extent

    # ----------------------------------------------------------------- public
    def render(
        self,
        data: mujoco.MjData,
        camera: str | int,
        rgb: bool = True,
        depth: bool = True,
        segmentation: bool = False,
    ) -> RenderedView:
        """Render one camera of `data` (positions must be current: mj_forward or mj_step ran)."""
        cam_id = self._camera_id(camera)
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_CAMERA, cam_id) or str(cam_id)
        self._gl.make_current()
        self._camera.fixedcamid = cam_id
        mujoco.mjv_updateScene(
            self.model, data, self._option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        rgb_out = depth_out = seg_out = None
        if rgb or depth:
            mujoco.mjr_render(self._rect, self._scene, self._con)
            mujoco.mjr_readPixels(
                self._rgb_buf if rgb else None, self._depth_buf if depth else None, self._rect, self._con
            )
            if rgb:
                rgb_out = np.ascontiguousarray(self._rgb_buf[::-1])
            if depth:
                depth_out = self._depth_to_metres(self._depth_buf[::-1])
        if segmentation:
            seg_out = self._render_segmentation()
        return RenderedView(name, rgb_out, depth_out, seg_out)

    def render_cameras(
        self,
        data: mujoco.MjData,
        cameras: list[str] | tuple[str, ...],
        rgb: bool = True,
        depth: bool = True,
        segmentation: bool = False,
    ) -> dict[str, RenderedView]:
        """Render each named camera; returns camera name -> RenderedView, in the given order."""
        return {c: self.render(data, c, rgb=rgb, depth=depth, segmentation=segmentation) for c in cameras}

    def close(self) -> None:
        """Free the OpenGL context and MuJoCo's render context (idempotent)."""
        if getattr(self, "_con", None) is not None:
            self._gl.make_current()
            self._con.free()
            self._con = None
        if getattr(self, "_gl", None) is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: the GL library may already be gone
            pass

    # ----------------------------------------------------------------- private
    def _camera_id(self, camera: str | int) -> int:
        if isinstance(camera, str):
            cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam_id < 0:
                names = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(self.model.ncam)]
                raise SimError(f"no camera named '{camera}' in the model (cameras: {', '.join(map(str, names))})")
            return cam_id
        if not 0 <= int(camera) < self.model.ncam:
            raise SimError(f"camera id {camera} out of range 0..{self.model.ncam - 1}")
        return int(camera)

    def _depth_to_metres(self, depth_raw: np.ndarray) -> np.ndarray:
        """Reversed-z window depth (1 at the near plane, 0 at the far plane) -> metric z-depth, 0 = no hit."""
        near, far = np.float64(np.float32(self.near_m)), np.float64(np.float32(self.far_m))
        # Perspective depth in MuJoCo's reversed-z mapping: z_win = near * (far - z) / (z * (far - near)).
        raw = depth_raw.astype(np.float64)
        z = near * far / (raw * (far - near) + near)
        z[raw <= 0.0] = 0.0  # the far plane: nothing was hit
        return z.astype(np.float32)

    def _render_segmentation(self) -> np.ndarray:
        flags = self._scene.flags
        saved = (bool(flags[mujoco.mjtRndFlag.mjRND_SEGMENT]), bool(flags[mujoco.mjtRndFlag.mjRND_IDCOLOR]))
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_render(self._rect, self._scene, self._con)
            mujoco.mjr_readPixels(self._rgb_buf, None, self._rect, self._con)
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT], flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = saved
        img = self._rgb_buf[::-1].astype(np.int32)
        segid = img[..., 0] + (img[..., 1] << 8) + (img[..., 2] << 16)  # 0 = background, else scene geom + 1
        ngeom = self._scene.ngeom
        lut = np.full(ngeom + 1, -1, dtype=np.int32)
        for i in range(ngeom):
            g = self._scene.geoms[i]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        segid = np.clip(segid, 0, ngeom)
        return lut[segid]


#: Renderers still open; closed at exit, before the OpenGL bindings are torn down (OSMesa's context
#: cannot be freed during interpreter shutdown and prints a traceback otherwise).
_LIVE_RENDERERS: weakref.WeakSet[Renderer] = weakref.WeakSet()


@atexit.register
def _close_live_renderers() -> None:
    for renderer in list(_LIVE_RENDERERS):
        try:
            renderer.close()
        except Exception:  # best effort at exit
            pass


def _make_gl_context(width: int, height: int):
    backend = gl_backend()
    errors = []
    for name in (backend, "osmesa") if backend == "egl" else (backend,):
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            else:
                os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
                from mujoco.osmesa import GLContext
            return GLContext(width, height)
        except Exception as exc:  # the backend's library is missing or cannot create a context
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
    raise SimError("cannot create an offscreen OpenGL context (" + "; ".join(errors) + ")")
