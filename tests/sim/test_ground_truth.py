"""Ground truth: part annotations registered with the renders, visible fractions, targets, JSON."""

import json

import numpy as np
import pytest

from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.rig import Rig
from zerodex.sim.ground_truth import object_truths, view_truth
from zerodex.sim.objects import build_object
from zerodex.sim.scene import make_scene
from zerodex.sim.world import TABLE_TOP_Z_M, PlacedObject, build_world

W, H = 160, 120


@pytest.fixture(scope="module")
def scene():
    s = make_scene("pour_kettle", 1, n_cameras=3, width=W, height=H)
    views = s.render()
    yield s, views, s.ground_truth(views)
    s.close()


def test_part_annotations_lie_on_their_parts(scene):
    s, views, gt = scene
    checked = 0
    for name, obj in gt.objects.items():
        model = obj.model
        for part in obj.part_names:
            if part in ("opening", "support"):
                # a region's centre lies inside its region box, in the object's frame
                c_obj = (gt.objects[name].part_centers_world[part] - obj.T_world_obj[:3, 3]) @ obj.T_world_obj[:3, :3]
                assert model.region(part).contains_obj(c_obj[None])[0]
                continue
            # the part's centre lies within the part's own world bounding box
            mesh = obj.part_mesh_world(part)
            lo, hi = mesh.bounds
            c = obj.part_centers_world[part]
            assert np.all(c >= lo - 1e-3) and np.all(c <= hi + 1e-3), (name, part)
            for cam_name, view in views.items():
                vt = gt.views[cam_name]
                if vt.visible_fraction[(name, part)] < 0.5 or vt.unoccluded_px[(name, part)] < 20:
                    continue
                # the part's centre projects inside the box of the pixels the render shows for the part
                seen = np.isin(view.geom_ids, s.world.part_geom_ids(name, part))
                rows, cols = np.nonzero(seen)
                u, v = s.rig[cam_name].project(c[None]).uv_px[0]
                assert cols.min() - 2 <= u <= cols.max() + 2 and rows.min() - 2 <= v <= rows.max() + 2, (name, part, cam_name)
                # and every pixel the render shows for the part lies in the projection of the part's mesh
                assert vt.visible_px[(name, part)] <= vt.unoccluded_px[(name, part)] * 1.02 + 2
                checked += 1
    assert checked >= 5


def test_targets_are_the_named_part_centres(scene):
    s, _, gt = scene
    spec = s.scenario.spec
    for tname, t in spec.targets.items():
        (obj,) = t.objects
        assert np.allclose(gt.targets_world[tname], gt.objects[obj].part_centers_world[t.part])
    assert gt.roles == {"tool": ("kettle",), "destination": ("mug",)}


def test_ground_truth_document_is_plain_json(scene):
    _, _, gt = scene
    doc = json.loads(json.dumps(gt.to_dict(), allow_nan=False))
    assert doc["scenario"] == "pour_kettle" and doc["seed"] == 1
    assert set(doc["objects"]) == set(gt.objects)
    assert doc["labels"][0] == ["background", ""]
    mesh = gt.objects["kettle"].mesh_world()
    assert np.allclose(mesh.vertices.mean(axis=0), gt.objects["kettle"].T_world_obj[:3, 3], atol=0.15)


def test_occlusion_lowers_the_visible_fraction():
    K = intrinsics_from_vertical_fov(W, H, np.radians(60))
    target_xy = np.array([0.05, 0.0])
    eye = np.array([0.55, 0.0, TABLE_TOP_Z_M + 0.12])
    cam = Camera("probe", K, W, H, T_world_cam_look_at(eye, np.array([0.05, 0.0, TABLE_TOP_Z_M + 0.05])))
    rig = Rig((cam,))
    box = build_object("can", "box")
    wall = build_object("book", "wall")  # lies flat: occludes nothing from this low camera
    placed_clear = [
        PlacedObject(box, (*target_xy, TABLE_TOP_Z_M + box.rest_height_m)),
        PlacedObject(wall, (-0.25, 0.3, TABLE_TOP_Z_M + wall.rest_height_m)),
    ]
    tall = build_object("bottle", "occluder")
    placed_occluded = [
        PlacedObject(box, (*target_xy, TABLE_TOP_Z_M + box.rest_height_m)),
        PlacedObject(tall, (0.30, 0.0, TABLE_TOP_Z_M + tall.rest_height_m)),
    ]
    fractions = []
    for placed in (placed_clear, placed_occluded):
        world = build_world(placed, rig, include_robot=False)
        r = world.renderer()
        vt = view_truth(world, cam, r.render(world.data, "probe", rgb=False, depth=False, segmentation=True).geom_ids)
        fractions.append(vt.visible_fraction[("box", "body")])
        assert object_truths(world, {})["box"].category == "can"
        world.close()
    clear, occluded = fractions
    assert clear > 0.97
    assert occluded < clear - 0.1
