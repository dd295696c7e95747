import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zerodex.geometry import Camera, GeometryError, RigError, T_world_cam_look_at
from tests.geometry.helpers import make_camera


def test_point_on_optical_axis_projects_to_principal_point():
    cam = make_camera(eye=(0.0, -1.0, 0.5), target=(0.0, 0.0, 0.5))
    proj = cam.project(np.array([[0.0, 0.0, 0.5]]))
    assert np.allclose(proj.uv_px[0], cam.K[:2, 2], atol=1e-9)
    assert proj.depth_m[0] == pytest.approx(1.0, abs=1e-12)
    assert proj.in_front[0] and proj.in_image[0]


def test_look_at_gives_opencv_axes_image_y_down_world_z_up():
    cam = make_camera(eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0))
    # A point above the axis in the world (z up) appears higher in the image (smaller v).
    above = cam.project(np.array([[0.0, 0.0, 0.1]])).uv_px[0]
    right = cam.project(np.array([[0.1, 0.0, 0.0]])).uv_px[0]
    assert above[1] < cam.K[1, 2]
    assert right[0] > cam.K[0, 2]


def test_points_behind_camera_are_masked():
    cam = make_camera(eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0))
    proj = cam.project(np.array([[0.0, -2.0, 0.0], [0.0, 1.0, 0.0]]))
    assert not proj.in_front[0] and np.all(np.isnan(proj.uv_px[0]))
    assert proj.in_front[1] and proj.in_image[1]


def test_closed_form_projection_matches_pinhole_formula_to_1e9():
    K = np.array([[500.0, 0.0, 320.0], [0.0, 510.0, 240.0], [0.0, 0.0, 1.0]])
    cam = Camera("c", K, 640, 480, np.eye(4))
    pts = np.array([[0.1, -0.2, 2.0], [0.0, 0.0, 1.0], [-0.3, 0.25, 1.5]])
    expected = np.stack([500 * pts[:, 0] / pts[:, 2] + 320, 510 * pts[:, 1] / pts[:, 2] + 240], axis=1)
    assert np.max(np.abs(cam.project_points(pts) - expected)) < 1e-9


def test_pixels_at_depth_back_project_to_the_projected_point():
    cam = make_camera(dist=(0.1, -0.05, 0.001, -0.002, 0.01))
    pts = np.array([[0.05, 0.02, 0.1], [-0.2, 0.1, 0.0]])
    proj = cam.project(pts)
    back = cam.pixels_at_depth_to_world(proj.uv_px, proj.depth_m)
    assert np.max(np.abs(back - pts)) < 1e-9


@given(
    x=st.floats(-0.4, 0.4), y=st.floats(-0.4, 0.4), z=st.floats(-0.1, 0.4),
    k1=st.floats(-0.2, 0.2), p1=st.floats(-0.01, 0.01),
)
def test_ray_through_projection_passes_through_the_point(x, y, z, k1, p1):
    cam = make_camera(dist=(k1, 0.01, p1, 0.0, 0.0))
    pt = np.array([[x, y, z]])
    uv = cam.project_points(pt)
    origin, direction = cam.pixels_to_rays_world(uv)
    v = pt[0] - origin[0]
    dist_to_ray = np.linalg.norm(v - (v @ direction[0]) * direction[0])
    assert dist_to_ray < 1e-8
    assert v @ direction[0] > 0


def test_undistort_inverts_distortion():
    cam = make_camera(dist=(-0.25, 0.08, 0.001, 0.0005, -0.01))
    ideal = Camera("ideal", cam.K, cam.width, cam.height, cam.T_world_cam)
    pts = np.array([[0.1, 0.1, 0.2], [-0.3, 0.2, 0.1]])
    assert np.max(np.abs(cam.undistort_pixels(cam.project_points(pts)) - ideal.project_points(pts))) < 1e-8


def test_scaled_threshold_follows_image_diagonal():
    assert make_camera().scaled_threshold_px(20.0) == pytest.approx(20.0)
    big = make_camera(width=1280, height=960)
    assert big.scaled_threshold_px(20.0) == pytest.approx(40.0)


def test_vlm_coordinates_round_trip_and_corners():
    cam = make_camera()
    uv = np.array([[-0.5, -0.5], [639.5, 479.5], [100.25, 37.0]])
    yx = cam.pixels_to_yx_1000(uv)
    assert np.allclose(yx[0], [0.0, 0.0]) and np.allclose(yx[1], [1000.0, 1000.0])
    assert np.allclose(cam.yx_1000_to_pixels(yx), uv, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(K=[[-500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), "focal length must be positive"),
        (dict(K=[[500.0, 0, 900], [0, 500, 240], [0, 0, 1]]), "principal point"),
        (dict(K=[[500.0, 0, 320], [0, 500, 240]]), "shape"),
        (dict(K=[[500.0, 0, np.nan], [0, 500, 240], [0, 0, 1]]), "NaN"),
        (dict(width=0), "field .width. must be 1 to 100000 px, got 0"),
        (dict(dist=[0.1, 0.2, 0.3]), "coefficients"),
        (dict(T_world_cam=np.diag([1.0, 1.0, 1.03, 1.0])), "not orthonormal"),
        (dict(T_world_cam=np.diag([1.0, 1.0, -1.0, 1.0])), "reflection"),
    ],
)
def test_camera_validation_names_camera_and_field(kwargs, message):
    args = dict(name="left", K=[[500.0, 0, 320], [0, 500, 240], [0, 0, 1]], width=640, height=480, T_world_cam=np.eye(4))
    args.update(kwargs)
    with pytest.raises(RigError, match=message) as info:
        Camera(**args)
    assert "camera 'left'" in str(info.value)


def test_camera_arrays_are_read_only_copies():
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    cam = Camera("c", K, 640, 480, np.eye(4))
    K[0, 0] = 1.0
    assert cam.K[0, 0] == 500.0
    with pytest.raises(ValueError):
        cam.K[0, 0] = 3.0


def test_bad_point_shape_is_a_geometry_error():
    with pytest.raises(GeometryError, match=r"\(N, 3\)"):
        make_camera().project(np.zeros((4, 2)))


def test_look_at_rejects_degenerate_input():
    with pytest.raises(GeometryError):
        T_world_cam_look_at(np.zeros(3), np.zeros(3))
    with pytest.raises(GeometryError):
        T_world_cam_look_at(np.zeros(3), np.array([0.0, 0.0, 1.0]))


@pytest.mark.parametrize("name", ["cams/left", "..\\left", "..", "."])
def test_camera_names_that_are_not_plain_file_names_are_rejected(name):
    # Camera names become file names in captures and run directories (images/<name>.png).
    with pytest.raises(RigError, match="camera name"):
        Camera(name, [[500.0, 0, 320], [0, 500, 240], [0, 0, 1]], 640, 480, np.eye(4))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(width=1e30), r"field 'width' must be 1 to 100000 px, got 1e\+30"),
        (dict(height=200_000), "field 'height' must be 1 to 100000 px, got 200000"),
        (dict(width="640"), "field 'width' must be an integer"),
        (dict(width=True), "field 'width' must be an integer"),
        (dict(K=[[1e30, 0, 320], [0, 1e30, 240], [0, 0, 1]]), r"focal length fx = 1e\+30 px is implausible"),
        (dict(K=[[500.0, 0, 320], [0, 1e6, 240], [0, 0, 1]]), r"focal length fy = 1e\+06 px is implausible"),
        (dict(K=[[1.0, 0, 320], [0, 1.0, 240], [0, 0, 1]]), "focal length fx = 1 px is implausible"),
    ],
)
def test_camera_rejects_implausible_image_size_and_focal_length(kwargs, message):
    args = dict(name="left", K=[[500.0, 0, 320], [0, 500, 240], [0, 0, 1]], width=640, height=480, T_world_cam=np.eye(4))
    args.update(kwargs)
    with pytest.raises(RigError, match=message) as info:
        Camera(**args)
    assert "camera 'left'" in str(info.value)


@pytest.mark.parametrize("vfov_deg", [1.0, 30.0, 90.0, 170.0])
def test_camera_accepts_fields_of_view_from_telephoto_to_very_wide(vfov_deg):
    # The focal-length bounds are stated relative to the image's longer side: 0.02 to 1000 times it.
    assert make_camera(vfov_deg=vfov_deg).K[0, 0] > 0
    assert make_camera(width=1, height=1, vfov_deg=vfov_deg).width == 1
