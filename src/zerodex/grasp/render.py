"""Pictures of a grasp: the hand's visual meshes around the object in MuJoCo, from a chosen angle.

Needs an OpenGL context (`MUJOCO_GL=egl` headless).
"""

from __future__ import annotations

import mujoco
import numpy as np

from zerodex.grasp.grasp import Grasp
from zerodex.grasp.scene import GraspScene


def render_grasp(scene: GraspScene, grasp: Grasp, azimuth_deg: float = 30.0, elevation_deg: float = -20.0,
                 width: int = 640, height: int = 480, squeeze: bool = False) -> np.ndarray:
    """(H, W, 3) uint8 image of `grasp` in `scene` (build it with `visual=True` to see the real meshes),
    fingers at the grasp command (or the squeeze command), camera looking at the object's centre."""
    q = grasp.q_squeeze_rad if squeeze else grasp.q_grasp_rad
    scene.set_grasp(grasp.T_obj_palm, q)
    cam = mujoco.MjvCamera()
    centre = np.concatenate([h.vertices for h in scene.object.hulls_obj]).mean(axis=0)
    cam.lookat[:] = 0.5 * (centre + grasp.T_obj_palm[:3, 3])
    cam.distance = 0.2 + 2.0 * scene.object.size_m
    cam.azimuth, cam.elevation = azimuth_deg, elevation_deg
    with mujoco.Renderer(scene.model, height, width) as renderer:
        renderer.update_scene(scene.data, cam)
        return renderer.render()
