"""Pictures of a grasp: the hand's visual meshes around the object in MuJoCo, from a chosen angle.

Needs an OpenGL context (`MUJOCO_GL=egl` headless).
"""

from __future__ import annotations

import mujoco
import numpy as np

from zerodex.grasp.grasp import Grasp
from zerodex.grasp.scene import GraspScene


#: Region points drawn at most (a spread subset), and their radius (m) and colour.
REGION_MARKERS = 150
REGION_MARKER_RADIUS_M = 0.0015
REGION_RGBA = (0.1, 0.8, 0.3, 1.0)


def render_grasp(scene: GraspScene, grasp: Grasp, azimuth_deg: float = 30.0, elevation_deg: float = -20.0,
                 width: int = 640, height: int = 480, squeeze: bool = False,
                 region_points_obj: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) uint8 image of `grasp` in `scene` (build it with `visual=True` to see the real meshes),
    fingers at the grasp command (or the squeeze command), camera looking at the object's centre;
    the region's points, when given, as small green dots (at most `REGION_MARKERS`)."""
    q = grasp.q_squeeze_rad if squeeze else grasp.q_grasp_rad
    scene.set_grasp(grasp.T_obj_palm, q)
    cam = mujoco.MjvCamera()
    centre = np.concatenate([h.vertices for h in scene.object.hulls_obj]).mean(axis=0)
    cam.lookat[:] = 0.5 * (centre + grasp.T_obj_palm[:3, 3])
    cam.distance = 0.2 + 2.0 * scene.object.size_m
    cam.azimuth, cam.elevation = azimuth_deg, elevation_deg
    with mujoco.Renderer(scene.model, height, width) as renderer:
        renderer.update_scene(scene.data, cam)
        if region_points_obj is not None and len(region_points_obj):
            pts = np.asarray(region_points_obj, dtype=np.float64)
            pts = pts[np.linspace(0, len(pts) - 1, min(REGION_MARKERS, len(pts))).astype(int)]
            _add_markers(renderer.scene, pts)
        return renderer.render()


def _add_markers(mjv_scene: mujoco.MjvScene, points_world: np.ndarray) -> None:
    for p in points_world:
        if mjv_scene.ngeom >= mjv_scene.maxgeom:
            return
        mujoco.mjv_initGeom(mjv_scene.geoms[mjv_scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                            np.full(3, REGION_MARKER_RADIUS_M), p, np.eye(3).flatten(), np.array(REGION_RGBA, dtype=np.float32))
        mjv_scene.ngeom += 1
