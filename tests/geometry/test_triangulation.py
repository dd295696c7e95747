"""Triangulation: closed-form cases, round trips, refinement, Jacobian and cheirality."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zerodex.geometry import (
    Camera,
    GeometryError,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.triangulation import (
    refine_point,
    reprojection_errors,
    reprojection_jacobian,
    reprojection_residuals,
    triangulate,
    triangulate_dlt,
)


def ring_cameras(n, radius=1.2, height=0.8, target=(0.0, 0.0, 0.1), dist=(), size=(640, 480)):
    K = intrinsics_from_vertical_fov(size[0], size[1], np.deg2rad(55.0))
    cams = []
    for i in range(n):
        angle = 2 * np.pi * i / n + 0.3
        eye = np.array([radius * np.cos(angle), radius * np.sin(angle), height + 0.1 * i])
        cams.append(Camera(f"cam{i}", K, size[0], size[1], T_world_cam_look_at(eye, target), np.array(dist, dtype=float)))
    return cams


def project_all(cams, point):
    return np.concatenate([cam.project_points(point) for cam in cams], axis=0)


def test_point_reprojects_to_its_pixel_in_known_cameras():
    # A camera at the origin looking along +y (world z up): K [R | t] by hand.
    K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # cam x=world x, y=-z, z=y
    cam = Camera("front", K, 640, 480, T)
    point = np.array([0.2, 2.0, 0.1])
    # camera frame: (0.2, -0.1, 2.0) -> u = 320 + 500 * 0.1, v = 240 - 500 * 0.05
    uv = cam.project_points(point)[0]
    assert np.allclose(uv, [370.0, 215.0], atol=1e-9)
    errors, depths = reprojection_errors(cam.projection_matrix[None], uv[None], point)
    assert errors[0] < 1e-9
    assert depths[0] == pytest.approx(2.0, abs=1e-12)


def test_triangulating_exact_projections_returns_the_point():
    cams = ring_cameras(4)
    point = np.array([0.07, -0.12, 0.18])
    result = triangulate(cams, project_all(cams, point))
    assert np.allclose(result.point_world, point, atol=1e-9)
    assert result.max_error_px < 1e-9
    assert result.all_in_front
    assert result.camera_names == ("cam0", "cam1", "cam2", "cam3")


def test_dlt_alone_is_exact_on_noise_free_pixels():
    cams = ring_cameras(3)
    point = np.array([-0.2, 0.1, 0.05])
    P = np.stack([c.projection_matrix for c in cams])
    X = triangulate_dlt(P, project_all(cams, point), image_sizes_px=[[640, 480]] * 3)
    assert np.allclose(X, point, atol=1e-9)
    X2 = triangulate_dlt(P, project_all(cams, point))  # normalization from the observations
    assert np.allclose(X2, point, atol=1e-9)


def test_dlt_is_exact_far_from_the_world_origin():
    # Hartley/world normalization: a rig 5 km from the origin still triangulates to the micrometre.
    offset = np.array([5000.0, -3000.0, 10.0])
    base = ring_cameras(3)
    cams = [c.with_pose(c.T_world_cam + np.pad(offset[:, None], ((0, 1), (3, 0)))) for c in base]
    point = offset + np.array([0.05, 0.02, 0.1])
    result = triangulate(cams, project_all(cams, point))
    assert np.allclose(result.point_world, point, atol=1e-6)


def test_distorted_cameras_triangulate_through_undistortion():
    cams = ring_cameras(3, dist=(-0.2, 0.05, 0.001, -0.0005, 0.0))
    point = np.array([0.15, 0.1, 0.2])
    result = triangulate(cams, project_all(cams, point))
    assert np.allclose(result.point_world, point, atol=1e-8)


@given(
    x=st.floats(-0.3, 0.3),
    y=st.floats(-0.3, 0.3),
    z=st.floats(0.0, 0.4),
    n=st.integers(2, 6),
)
def test_project_then_triangulate_round_trip(x, y, z, n):
    cams = ring_cameras(n)
    point = np.array([x, y, z])
    result = triangulate(cams, project_all(cams, point))
    assert np.allclose(result.point_world, point, atol=1e-8)
    assert np.all(result.reprojection_errors_px < 1e-6)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 5),
    point=st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
)
def test_round_trip_from_random_camera_poses(seed, n, point):
    # Cameras anywhere on a shell 0.8-2 m around the origin, each looking near it, rolled at random.
    rng = np.random.default_rng(seed)
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(60.0))
    cams = []
    for i in range(n):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        eye = direction * rng.uniform(0.8, 2.0)
        up = np.cross(direction, rng.normal(size=3))
        cams.append(Camera(f"c{i}", K, 640, 480, T_world_cam_look_at(eye, rng.uniform(-0.05, 0.05, 3), up_world=up)))
    X = np.array(point)
    centres = np.stack([c.center_world for c in cams])
    rays = (X - centres) / np.linalg.norm(X - centres, axis=1, keepdims=True)
    if n == 2 and abs(rays[0] @ rays[1]) > 0.999:
        return  # nearly parallel rays: the point is ill-conditioned, not a round-trip failure
    result = triangulate(cams, project_all(cams, X))
    assert np.allclose(result.point_world, X, atol=1e-7)


def test_refinement_lowers_the_reprojection_error_of_noisy_dlt():
    rng = np.random.default_rng(3)
    cams = ring_cameras(5)
    point = np.array([0.1, 0.0, 0.1])
    uv = project_all(cams, point) + rng.normal(0.0, 4.0, (5, 2))
    linear = triangulate(cams, uv, refine=False)
    refined = triangulate(cams, uv)
    assert refined.refined and refined.converged
    assert np.sum(refined.reprojection_errors_px**2) < np.sum(linear.reprojection_errors_px**2)
    # The refined point is a stationary point of the cost: the Gauss-Newton step J^+ r is nil.
    P = np.stack([c.projection_matrix for c in cams])
    J = reprojection_jacobian(P, refined.point_world)
    step = np.linalg.lstsq(J, reprojection_residuals(P, uv, refined.point_world), rcond=None)[0]
    assert np.linalg.norm(step) < 1e-9


def test_refinement_agrees_with_scipy_least_squares():
    from scipy.optimize import least_squares

    rng = np.random.default_rng(11)
    cams = ring_cameras(4)
    P = np.stack([c.projection_matrix for c in cams])
    uv = project_all(cams, np.array([0.0, 0.1, 0.2])) + rng.normal(0.0, 5.0, (4, 2))
    ours, _, converged = refine_point(P, uv, np.array([0.02, 0.08, 0.25]))
    ref = least_squares(lambda X: reprojection_residuals(P, uv, X), np.array([0.02, 0.08, 0.25]), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert converged
    assert np.allclose(ours, ref.x, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    cams = ring_cameras(4)
    P = np.stack([c.projection_matrix for c in cams])
    X = rng.uniform(-0.3, 0.3, 3)
    uv = project_all(cams, X) + rng.normal(0.0, 10.0, (4, 2))
    J = reprojection_jacobian(P, X)
    h = 1e-6
    J_fd = np.stack(
        [(reprojection_residuals(P, uv, X + h * e) - reprojection_residuals(P, uv, X - h * e)) / (2 * h) for e in np.eye(3)],
        axis=1,
    )
    assert J.shape == (8, 3)
    assert np.allclose(J, J_fd, rtol=1e-6, atol=1e-4)


def test_point_behind_a_camera_raises_or_is_flagged():
    cams = ring_cameras(2)
    point = np.array([0.0, 0.0, 0.1])
    uv = project_all(cams, point)
    # Mirror cam0's centre through the point, same orientation and pixel: its ray's line still
    # passes through the point, but behind the camera.
    T = cams[0].T_world_cam.copy()
    T[:3, 3] = 2 * point - T[:3, 3]
    moved = cams[0].with_pose(T)
    with pytest.raises(GeometryError, match="behind camera 'cam0'"):
        triangulate([moved, cams[1]], uv)
    flagged = triangulate([moved, cams[1]], uv, require_in_front=False)
    assert np.allclose(flagged.point_world, point, atol=1e-9)
    assert not flagged.all_in_front
    assert flagged.in_front.tolist() == [False, True]
    assert flagged.depths_m[0] < 0


def test_degenerate_and_malformed_input_raise_geometry_error():
    cams = ring_cameras(2)
    point = np.array([0.0, 0.0, 0.1])
    uv = project_all(cams, point)
    with pytest.raises(GeometryError, match="at least two views"):
        triangulate(cams[:1], uv[:1])
    with pytest.raises(GeometryError, match="shape"):
        triangulate(cams, uv[:1])
    with pytest.raises(GeometryError, match="cam1.*not finite"):
        triangulate(cams, np.array([uv[0], [np.nan, 1.0]]))
    same = [cams[0], cams[0].renamed("twin")]
    with pytest.raises(GeometryError, match="degenerate"):
        triangulate(same, np.stack([uv[0], uv[0]]))
