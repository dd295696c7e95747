import numpy as np
import pytest
import trimesh

from tests.grounding.helpers import look_at_camera, mug_world, ring_of_cameras, table_mesh
from zerodex.grounding.affordance import (
    AffordanceView,
    box_yx_1000_to_pixels,
    visible_points,
    vote_affordance_region,
)
from zerodex.grounding.errors import AffordanceError, EmptyAffordanceRegionError

MUG, IS_HANDLE, _ = mug_world()
TABLE = table_mesh()
CAMS = ring_of_cameras(5)


def handle_box(cam, margin_px=3.0):
    """The box a VLM would draw around the handle: None when the camera looks from the far side."""
    direction = cam.center_world[:2] / np.linalg.norm(cam.center_world[:2])
    if direction[0] < -0.5:
        return None
    uv = cam.project(MUG.vertices[IS_HANDLE]).uv_px
    lo = uv.min(axis=0) - margin_px
    hi = uv.max(axis=0) + margin_px
    yx = cam.pixels_to_yx_1000(np.array([lo, hi]))
    return tuple(np.clip([yx[0, 0], yx[0, 1], yx[1, 0], yx[1, 1]], 0, 1000))


def render_depth(cam, scene):
    """(H, W) z-depth of `scene` by casting one ray per pixel."""
    u, v = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    origins, dirs = cam.pixels_to_rays_world(uv)
    _, ray_idx, hits = scene.ray.intersects_id(origins, dirs, return_locations=True, multiple_hits=False)
    depth = np.zeros(uv.shape[0], np.float32)
    depth[ray_idx] = cam.transform_world_to_cam(hits)[:, 2]
    return depth.reshape(cam.height, cam.width)


def handle_centre_world():
    w = np.zeros(len(MUG.vertices))
    for k in range(3):
        np.add.at(w, MUG.faces[:, k], MUG.area_faces / 3)
    w = w[IS_HANDLE]
    return (MUG.vertices[IS_HANDLE] * w[:, None]).sum(0) / w.sum()


def _check_region_on_handle(region):
    # Boxes also frame the body wall seen through the handle's opening, so some wall vertices join.
    on_handle = IS_HANDLE[region.vertex_indices]
    assert on_handle.mean() >= 0.5, f"precision {on_handle.mean():.2f}"
    assert on_handle.sum() >= 0.9 * IS_HANDLE.sum(), f"recall {on_handle.sum() / IS_HANDLE.sum():.2f}"
    assert np.linalg.norm(region.centroid_world - handle_centre_world()) < 0.01
    # Nothing from the far side of the body.
    assert np.all(region.points_world[:, 0] > 0.02)


def test_region_lies_on_the_mug_handle_with_raycast_visibility():
    views = [AffordanceView(cam, handle_box(cam)) for cam in CAMS]
    assert sum(v.box_yx_1000 is None for v in views) == 2
    region = vote_affordance_region(MUG, views, occluders=[TABLE])
    _check_region_on_handle(region)
    assert region.visibility == ("raycast",) * 3
    assert len(region.views_used) == 3
    assert np.all(region.vote_fraction[region.vertex_indices] >= 0.65)
    assert np.allclose(region.points_world, MUG.vertices[region.vertex_indices])


def test_region_lies_on_the_mug_handle_with_depth_visibility():
    scene = trimesh.util.concatenate([MUG, TABLE])
    views = [AffordanceView(cam, handle_box(cam), depth_m=render_depth(cam, scene)) for cam in CAMS[:3]]
    region = vote_affordance_region(MUG, views, visibility="depth")
    _check_region_on_handle(region)
    assert region.visibility == ("depth",) * 3


def test_occluded_vertices_do_not_count():
    cam = look_at_camera("front", [0.0, -0.9, 0.3], target_world=(0.0, 0.0, 0.05))
    wall = trimesh.creation.box((0.3, 0.02, 0.3))
    wall.apply_translation([0.0, -0.3, 0.1])
    open_view = visible_points(cam, MUG.vertices, scene=trimesh.util.concatenate([MUG]))
    walled = visible_points(cam, MUG.vertices, scene=trimesh.util.concatenate([MUG, wall]))
    assert open_view.sum() > 100
    assert walled.sum() == 0
    # The back of the mug is hidden by its own front.
    back = (MUG.vertices[:, 1] > 0.03) & (MUG.vertices[:, 2] < 0.095)  # far wall, not the top cap
    assert not np.any(open_view & back)


def test_box_conversion_spans_the_image_edges():
    cam = CAMS[0]
    assert np.allclose(box_yx_1000_to_pixels(cam, (0, 0, 1000, 1000)), [-0.5, -0.5, cam.width - 0.5, cam.height - 0.5])
    assert np.allclose(box_yx_1000_to_pixels(cam, (500, 250, 750, 500)), [159.5, 239.5, 319.5, 359.5])


def test_no_boxes_is_an_empty_region_with_reason():
    with pytest.raises(EmptyAffordanceRegionError, match="no view gave a box") as exc:
        vote_affordance_region(MUG, [AffordanceView(cam, None) for cam in CAMS])
    assert exc.value.reason == "no_boxes"


def test_camera_seeing_nothing_is_not_visible():
    away = look_at_camera("away", [0.0, -0.9, 0.5], target_world=(0.0, -2.0, 0.5))
    with pytest.raises(EmptyAffordanceRegionError, match="no boxed view sees the object") as exc:
        vote_affordance_region(MUG, [AffordanceView(away, (0, 0, 1000, 1000))])
    assert exc.value.reason == "not_visible"


def test_box_away_from_the_object_misses_it():
    with pytest.raises(EmptyAffordanceRegionError, match="'cam0': [0-9]+ seen, 0 in box") as exc:
        vote_affordance_region(MUG, [AffordanceView(CAMS[0], (0, 0, 50, 50))], occluders=[TABLE])
    assert exc.value.reason == "boxes_miss_object"


def test_contradicting_boxes_disagree():
    cam = CAMS[0]
    uv = cam.project(MUG.vertices).uv_px
    mid = np.median(uv[:, 0])
    lo, hi = uv.min(0), uv.max(0)
    left = cam.pixels_to_yx_1000(np.array([[lo[0] - 2, lo[1] - 2], [mid - 0.5, hi[1] + 2]]))
    right = cam.pixels_to_yx_1000(np.array([[mid + 0.5, lo[1] - 2], [hi[0] + 2, hi[1] + 2]]))
    twin = cam.renamed("cam0_again")
    views = [
        AffordanceView(cam, (left[0, 0], left[0, 1], left[1, 0], left[1, 1])),
        AffordanceView(twin, (right[0, 0], right[0, 1], right[1, 0], right[1, 1])),
    ]
    with pytest.raises(EmptyAffordanceRegionError, match="boxes disagree.*best 0.50") as exc:
        vote_affordance_region(MUG, views, occluders=[TABLE])
    assert exc.value.reason == "boxes_disagree"


@pytest.mark.parametrize(
    "box, message",
    [
        ((10, 10, 5, 20), "y2 <= y1"),
        ((0, 0, 1200, 10), "outside 0..1000"),
        ((0, 0, 10), "4 finite numbers"),
    ],
)
def test_malformed_boxes_name_the_view(box, message):
    with pytest.raises(AffordanceError, match=f"view 'cam0'.*{message}"):
        AffordanceView(CAMS[0], box)


def test_depth_visibility_without_depth_is_rejected():
    with pytest.raises(AffordanceError, match="view 'cam0': visibility='depth' but the view has no depth image"):
        vote_affordance_region(MUG, [AffordanceView(CAMS[0], (0, 0, 1000, 1000))], visibility="depth")
    with pytest.raises(AffordanceError, match="depth image is"):
        AffordanceView(CAMS[0], None, depth_m=np.zeros((10, 10), np.float32))


def test_region_on_the_object_library_mug_handle():
    from zerodex.sim.objects.registry import build_object

    mug = build_object("mug", "mug")
    mesh = mug.mesh_obj().copy()
    mesh.apply_translation([0.0, 0.0, mug.rest_height_m])
    handle_faces = np.asarray(mug.face_part_labels()) == "grasp"
    is_handle = np.zeros(len(mesh.vertices), bool)
    is_handle[np.unique(mesh.faces[handle_faces])] = True
    views = []
    for cam in CAMS:
        uv = cam.project(mesh.vertices[is_handle]).uv_px
        yx = cam.pixels_to_yx_1000(np.array([uv.min(0) - 3, uv.max(0) + 3]))
        views.append(AffordanceView(cam, tuple(np.clip([yx[0, 0], yx[0, 1], yx[1, 0], yx[1, 1]], 0, 1000))))
    region = vote_affordance_region(mesh, views, occluders=[TABLE])
    assert is_handle[region.vertex_indices].mean() > 0.9
    assert is_handle[region.vertex_indices].sum() > 0.8 * is_handle.sum()
    centre = mug.part_center_obj("grasp") + [0.0, 0.0, mug.rest_height_m]
    assert np.linalg.norm(region.centroid_world - centre) < 0.01


def _coarse_can_world():
    """A 16-sided can (r 3.3 cm, h 12 cm) standing on the table at x = 0.05, turned 30 degrees about z:
    its vertices are only the two rims."""
    can = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=16)
    T = trimesh.transformations.rotation_matrix(np.radians(30), [0, 0, 1])
    T[:3, 3] = [0.05, 0.0, 0.06]
    world = can.copy()
    world.apply_transform(T)
    return can, world, T


def _middle_band_boxes(world):
    """Each camera's box around the can's middle band (heights 3-9 cm): it holds no rim vertex."""
    views = []
    for cam in CAMS:
        ring = np.array([[0.05 + 0.033 * np.cos(a), 0.033 * np.sin(a), z] for a in np.linspace(0, 2 * np.pi, 48) for z in (0.035, 0.085)])
        uv = cam.project(ring).uv_px
        yx = cam.pixels_to_yx_1000(np.array([uv.min(0), uv.max(0)]))
        views.append(AffordanceView(cam, tuple(np.clip([yx[0, 0], yx[0, 1], yx[1, 0], yx[1, 1]], 0, 1000))))
    return views


def test_dense_samples_cover_a_coarse_cans_side_between_its_rims():
    can, world, T = _coarse_can_world()
    views = _middle_band_boxes(world)
    region = vote_affordance_region(world, views, occluders=[TABLE], T_world_obj=T)
    assert region.sampling == "dense" and len(region.vertex_indices) == 0  # no rim vertex is in the boxes
    p, n = region.samples_world, region.sample_normals_world
    assert len(p) > 300 and p.shape == n.shape
    # on the side between the rims (the boxes, axis-aligned in images looking down, reach a little
    # above and below the band), centred on the band
    assert np.all((p[:, 2] > 0.01) & (p[:, 2] < 0.115)) and 0.05 < np.median(p[:, 2]) < 0.07
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0) and np.all(np.abs(n[:, 2]) < 1e-6)  # side faces
    # the object frame is the world frame undone by the pose
    p_obj, n_obj = region.samples_obj, region.sample_normals_obj
    assert np.allclose(p_obj @ T[:3, :3].T + T[:3, 3], p) and np.allclose(n_obj @ T[:3, :3].T, n)
    assert np.all(np.abs(can.nearest.signed_distance(p_obj[:200])) < 1e-6)  # on the can's surface
    with pytest.raises(EmptyAffordanceRegionError):
        vote_affordance_region(world, views, occluders=[TABLE], sampling="vertices")


def test_vertex_sampling_keeps_the_vertices_as_the_region_samples():
    region = vote_affordance_region(MUG, [AffordanceView(c, handle_box(c)) for c in CAMS], occluders=[TABLE], sampling="vertices")
    assert region.sampling == "vertices" and region.samples_obj is None
    assert np.allclose(region.samples_world, MUG.vertices[region.vertex_indices])
    assert np.all(region.sample_faces == -1)
    with pytest.raises(AffordanceError, match="sampling must be"):
        vote_affordance_region(MUG, [AffordanceView(c, handle_box(c)) for c in CAMS], sampling="faces")
