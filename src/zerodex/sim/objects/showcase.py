"""A contact sheet of the object library: every category on a plane, rendered offscreen.

Used to look at the library as a whole (docs/img/object_library.png) and to spot objects
that do not look like the real thing.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from zerodex.sim.objects.mujoco_spec import add_object_to_spec
from zerodex.sim.objects.registry import build_object, list_categories


def showcase_spec(categories: list[str] | None = None, seed: int = 0, spacing_m: float = 0.42) -> mujoco.MjSpec:
    """A world with one object of each category in a grid on a plane (row-major, sorted names)."""
    cats = list_categories() if categories is None else list(categories)
    cols = math.ceil(math.sqrt(len(cats) * 1.3))
    spec = mujoco.MjSpec()
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.quality.shadowsize = 0
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                           width=64, height=64, rgb1=[0.78, 0.76, 0.72], rgb2=[0.72, 0.70, 0.66])
    spec.add_material(name="grid", textures=["", "grid"], texrepeat=[20, 20])
    rows = math.ceil(len(cats) / cols)
    half = 0.5 * spacing_m * max(cols, rows) + 0.3
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[half, half, 0.05], material="grid")
    spec.worldbody.add_light(pos=[0.0, -0.5, 3.0], dir=[0.0, 0.2, -1.0], diffuse=[0.6, 0.6, 0.6], castshadow=False)
    rng = np.random.default_rng(seed)
    for k, cat in enumerate(cats):
        r, c = divmod(k, cols)
        x = (c - (cols - 1) / 2) * spacing_m
        y = ((rows - 1) / 2 - r) * spacing_m
        obj = build_object(cat, f"{cat}_0", rng=rng)
        add_object_to_spec(spec.worldbody, obj, (x, y, obj.rest_height_m), free=False)
    return spec


def render_showcase(width: int = 1280, height: int = 960, seed: int = 0, categories: list[str] | None = None,
                    azimuth_deg: float = 90.0, elevation_deg: float = -50.0) -> np.ndarray:
    """(height, width, 3) uint8 RGB image of `showcase_spec`, seen obliquely from -y."""
    spec = showcase_spec(categories, seed)
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    extent = max(np.ptp(data.geom_xpos[1:, 0]), np.ptp(data.geom_xpos[1:, 1]))
    cam.lookat[:] = [0.0, 0.0, 0.0]
    cam.distance = 1.15 * extent + 0.5
    cam.azimuth = azimuth_deg
    cam.elevation = elevation_deg
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=cam)
        return renderer.render().copy()
