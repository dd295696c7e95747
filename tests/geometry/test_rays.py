"""Ray candidates: the depth grid, the candidates' world points and their projections into other views."""

import numpy as np
import pytest

from zerodex.geometry import (
    Camera,
    GeometryError,
    Rig,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.rays import depth_grid, ray_candidates


def two_view_rig():
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(50.0))
    ref = Camera("ref", K, 640, 480, T_world_cam_look_at([0.0, -1.0, 0.5], [0.0, 0.0, 0.0]))
    side = Camera("side", K, 640, 480, T_world_cam_look_at([1.0, 0.0, 0.5], [0.0, 0.0, 0.0]))
    return Rig((ref, side))


def test_default_grid_is_half_to_two_metres_inclusive_in_5cm_steps():
    depths = depth_grid()
    assert depths.shape == (31,)
    assert depths[0] == 0.5 and depths[-1] == 2.0
    assert np.allclose(np.diff(depths), 0.05)
    assert depth_grid(1.0, 1.0, 0.1).tolist() == [1.0]
    assert depth_grid(0.5, 0.74, 0.1).tolist() == [0.5, 0.6, 0.7]


@pytest.mark.parametrize("args", [(0.0, 1.0, 0.1), (1.0, 0.5, 0.1), (0.5, 1.0, 0.0), (0.5, np.inf, 0.1)])
def test_bad_grids_raise(args):
    with pytest.raises(GeometryError, match="depth grid"):
        depth_grid(*args)


def test_candidates_lie_on_the_reference_ray_at_camera_z_depth():
    rig = two_view_rig()
    ref = rig["ref"]
    uv = np.array([410.0, 120.0])  # off-centre: z depth and ray distance differ
    result = ray_candidates(rig, "ref", uv)
    pts_cam = ref.transform_world_to_cam(result.points_world)
    assert np.allclose(pts_cam[:, 2], result.depths_m, atol=1e-12)
    assert np.allclose(ref.project_points(result.points_world), uv, atol=1e-9)
    # Distance along the ray is larger than z away from the principal point.
    assert np.all(np.linalg.norm(result.points_world - ref.center_world, axis=1) > result.depths_m)
    assert result.num_candidates == 31 and result.reference == "ref"


def test_projections_into_other_views_match_camera_project():
    rig = two_view_rig()
    result = ray_candidates(rig, "ref", np.array([320.0, 240.0]))
    assert result.views == ("side",)
    side = rig["side"]
    expected = side.project(result.points_world)
    assert np.allclose(result.uv_px_per_view[0], expected.uv_px, equal_nan=True)
    assert result.in_front[0].tolist() == expected.in_front.tolist()
    assert result.in_image[0].tolist() == expected.in_image.tolist()
    # The ray through the reference image centre hits the origin at depth |(0,-1,0.5)| ~ 1.118 m,
    # where the side camera (which looks at the origin) sees its image centre.
    k = int(np.argmin(np.abs(result.depths_m - np.sqrt(1.25))))
    assert np.linalg.norm(result.uv_px_per_view[0, k] - [319.5, 239.5]) < 60.0
    assert result.visible_in("side").size > 0


def test_visibility_flags_catch_points_behind_and_outside():
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(50.0))
    ref = Camera("ref", K, 640, 480, T_world_cam_look_at([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], up_world=(0, 1, 0)))
    # Looks back towards the reference camera from below the table: far candidates are behind it.
    facing = Camera("facing", K, 640, 480, T_world_cam_look_at([0.0, 0.0, -0.2], [0.0, 0.0, 1.0], up_world=(0, 1, 0)))
    # Looks away to the side: nothing of the ray is inside its image.
    away = Camera("away", K, 640, 480, T_world_cam_look_at([2.0, 0.0, 0.5], [4.0, 0.0, 0.5]))
    result = ray_candidates([ref, facing, away], "ref", np.array([319.5, 239.5]))
    f = result.view_index("facing")
    behind = result.depths_m >= 1.2 - 1e-9  # z at or below -0.2 m: not in front of the upward camera
    assert result.in_front[f].tolist() == (~behind).tolist()
    assert not np.any(result.in_image[f] & behind)
    assert np.all(np.isnan(result.uv_px_per_view[f][behind]))
    a = result.view_index("away")
    assert not np.any(result.in_image[a])
    assert result.visible_in("away").size == 0


def test_explicit_depths_and_errors():
    rig = two_view_rig()
    result = ray_candidates(rig, "ref", (300.0, 200.0), depths_m=[0.7, 1.3])
    assert result.depths_m.tolist() == [0.7, 1.3]
    with pytest.raises(GeometryError, match="no reference camera 'nope'"):
        ray_candidates(rig, "nope", (1.0, 1.0))
    with pytest.raises(GeometryError, match="finite"):
        ray_candidates(rig, "ref", (np.nan, 1.0))
    with pytest.raises(GeometryError, match="positive"):
        ray_candidates(rig, "ref", (1.0, 1.0), depths_m=[0.5, -1.0])
    with pytest.raises(GeometryError, match="no view named 'ref'"):
        result.view_index("ref")


def test_single_camera_rig_has_no_other_views():
    rig = Rig((two_view_rig()["ref"],))
    result = ray_candidates(rig, "ref", (320.0, 240.0), step_m=0.5)
    assert result.views == () and result.uv_px_per_view.shape == (0, 4, 2)
