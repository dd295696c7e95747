"""Offscreen rendering: RGB, metric depth, segmentation, and agreement with the exported Rig."""

import mujoco
import numpy as np
import pytest

from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.rig import Rig
from zerodex.sim.cameras import add_camera_to_spec, camera_from_mujoco
from zerodex.sim.errors import SimError
from zerodex.sim.render import Renderer

W, H = 160, 120
MARKER_WORLD = np.array([0.12, -0.07, 0.03])
MARKER_RADIUS_M = 0.012


def _rig() -> Rig:
    K = intrinsics_from_vertical_fov(W, H, np.radians(60.0))
    cams = [
        Camera("oblique", K, W, H, T_world_cam_look_at(np.array([0.6, 0.3, 0.5]), np.array([0.0, 0.0, 0.0]))),
        Camera("side", K, W, H, T_world_cam_look_at(np.array([-0.1, -0.7, 0.25]), np.array([0.05, 0.0, 0.05]))),
    ]
    return Rig(tuple(cams))


def _scene(rig: Rig):
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = W
    spec.visual.global_.offheight = H
    wb = spec.worldbody
    light = wb.add_light()
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.pos = [-0.3, -0.2, 1.5]
    light.dir = [0.3, 0.2, -1.0]
    light.castshadow = True
    floor = wb.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [2, 2, 0.1]
    floor.rgba = [0.8, 0.8, 0.8, 1]
    box = wb.add_geom()
    box.name = "box"
    box.type = mujoco.mjtGeom.mjGEOM_BOX
    box.size = [0.05, 0.04, 0.06]
    box.pos = [-0.05, 0.05, 0.06]
    box.rgba = [0.9, 0.1, 0.1, 1]
    marker = wb.add_geom()
    marker.name = "marker"
    marker.type = mujoco.mjtGeom.mjGEOM_SPHERE
    marker.size = [MARKER_RADIUS_M, 0, 0]
    marker.pos = MARKER_WORLD.tolist()
    marker.rgba = [0.1, 0.2, 0.9, 1]
    for cam in rig:
        add_camera_to_spec(spec, cam)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@pytest.fixture(scope="module")
def scene():
    rig = _rig()
    model, data = _scene(rig)
    renderer = Renderer(model, W, H)
    yield rig, model, data, renderer
    renderer.close()


def test_rgb_depth_and_segmentation_have_the_documented_types(scene):
    _, _, data, renderer = scene
    view = renderer.render(data, "oblique", segmentation=True)
    assert view.rgb.shape == (H, W, 3) and view.rgb.dtype == np.uint8
    assert view.depth_m.shape == (H, W) and view.depth_m.dtype == np.float32
    assert view.geom_ids.shape == (H, W) and view.geom_ids.dtype == np.int32
    assert set(np.unique(view.geom_ids)) <= {-1, 0, 1, 2}


def test_rig_projection_lands_on_the_pixel_the_segmentation_shows(scene):
    rig, model, data, renderer = scene
    marker_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "marker")
    for cam in rig:
        view = renderer.render(data, cam.name, rgb=False, depth=False, segmentation=True)
        u, v = cam.project(MARKER_WORLD[None]).uv_px[0]
        assert view.geom_ids[round(v), round(u)] == marker_id
        rows, cols = np.nonzero(view.geom_ids == marker_id)
        # the silhouette of a sphere is centred on its projected centre up to perspective (<0.3 px here)
        assert abs(cols.mean() - u) < 0.5 and abs(rows.mean() - v) < 0.5
        # the exported camera equals the one MuJoCo renders with
        back = camera_from_mujoco(model, data, cam.name, W, H)
        assert np.allclose(back.T_world_cam, cam.T_world_cam, atol=1e-6) and np.allclose(back.K, cam.K)


def test_depth_is_metric_z_along_the_optical_axis(scene):
    rig, model, data, renderer = scene
    cam = rig["oblique"]
    view = renderer.render(data, cam.name)
    # back-project every floor pixel with its depth: the points must lie on the floor plane z = 0
    floor_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    seg = renderer.render(data, cam.name, rgb=False, depth=False, segmentation=True).geom_ids
    rows, cols = np.nonzero(seg == floor_id)
    uv = np.stack([cols, rows], axis=1).astype(float)
    pts = cam.pixels_at_depth_to_world(uv, view.depth_m[rows, cols])
    assert np.max(np.abs(pts[:, 2])) < 2e-3
    # the marker's nearest surface point is at its centre's depth minus the radius
    u, v = cam.project(MARKER_WORLD[None]).uv_px[0]
    z_centre = cam.transform_world_to_cam(MARKER_WORLD[None])[0, 2]
    assert view.depth_m[round(v), round(u)] == pytest.approx(z_centre - MARKER_RADIUS_M, abs=2e-3)


def test_rendering_is_deterministic_and_shadows_are_optional(scene):
    _, model, data, renderer = scene
    a = renderer.render(data, "side")
    b = renderer.render(data, "side")
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_m, b.depth_m)
    with Renderer(model, W, H, shadows=True) as shadowed:
        s = shadowed.render(data, "side", depth=False)
    assert s.depth_m is None
    # a shadow darkens part of the floor; nothing else changes that much
    darker = a.rgb.astype(int).sum(axis=2) - s.rgb.astype(int).sum(axis=2)
    assert (darker > 60).sum() > 50


def test_unknown_camera_and_oversized_images_raise_sim_errors(scene):
    _, model, data, renderer = scene
    with pytest.raises(SimError, match="no camera named 'nope'"):
        renderer.render(data, "nope")
    with pytest.raises(SimError, match="offscreen buffer"):
        Renderer(model, W * 2, H)
