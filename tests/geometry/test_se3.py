"""SE(3) helpers: round trips, quaternions (w, x, y, z), interpolation and the two-anchor alignment."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zerodex.geometry import GeometryError, se3
from zerodex.geometry.se3 import (
    T_from_R_t,
    align_two_anchors,
    compose,
    interpolate,
    invert,
    matrix_to_quat_wxyz,
    quat_wxyz_to_matrix,
    slerp_wxyz,
    transform_points,
)

finite = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(finite, finite, finite, finite).filter(lambda q: np.linalg.norm(q) > 0.1)
vectors = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2))


def random_T(q, t):
    return T_from_R_t(quat_wxyz_to_matrix(q), t)


def rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_quaternion_order_is_w_first():
    # 90 degrees about z: w = cos 45, z = sin 45.
    R = quat_wxyz_to_matrix([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    assert np.allclose(R, rot_z(np.pi / 2), atol=1e-12)
    assert np.allclose(matrix_to_quat_wxyz(np.eye(3)), [1.0, 0.0, 0.0, 0.0])
    # Half turns exercise every branch of the matrix-to-quaternion conversion.
    for axis in np.eye(3):
        q = np.concatenate([[0.0], axis])
        assert np.allclose(matrix_to_quat_wxyz(quat_wxyz_to_matrix(q)), q, atol=1e-12)


@given(q=quats)
def test_quaternion_matrix_round_trip(q):
    q = np.array(q) / np.linalg.norm(q)
    R = quat_wxyz_to_matrix(q)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
    back = matrix_to_quat_wxyz(R)
    assert back[0] >= 0
    assert np.allclose(back, q if q[0] >= 0 else -q, atol=1e-9) or abs(q[0]) < 1e-9


@given(q=quats, t=vectors, p=vectors)
def test_invert_and_compose_round_trip(q, t, p):
    T = random_T(q, t)
    assert np.allclose(compose(T, invert(T)), np.eye(4), atol=1e-12)
    assert np.allclose(invert(invert(T)), T, atol=1e-12)
    point = np.array(p)
    assert np.allclose(transform_points(invert(T), transform_points(T, point)), point, atol=1e-12)


def test_compose_reads_left_to_right_like_frame_names():
    T_a_b = T_from_R_t(rot_z(np.pi / 2), [1.0, 0.0, 0.0])
    T_b_c = T_from_R_t(np.eye(3), [0.0, 2.0, 0.0])
    T_a_c = compose(T_a_b, T_b_c)
    # Origin of c is (0, 2, 0) in b, which is rotated to (-2, 0, 0) and shifted to (-1, 0, 0) in a.
    assert np.allclose(transform_points(T_a_c, [0.0, 0.0, 0.0]), [-1.0, 0.0, 0.0])
    assert np.allclose(compose(), np.eye(4))
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    assert transform_points(T_a_c, pts).shape == (2, 3)


def test_interpolation_slerps_rotation_and_lerps_translation():
    T0 = T_from_R_t(np.eye(3), [0.0, 0.0, 0.0])
    T1 = T_from_R_t(rot_z(np.pi / 2), [1.0, 2.0, 0.0])
    mid = interpolate(T0, T1, 0.5)
    assert np.allclose(mid[:3, :3], rot_z(np.pi / 4), atol=1e-12)
    assert np.allclose(mid[:3, 3], [0.5, 1.0, 0.0])
    path = interpolate(T0, T1, np.linspace(0.0, 1.0, 5))
    assert path.shape == (5, 4, 4)
    assert np.allclose(path[0], T0) and np.allclose(path[-1], T1, atol=1e-12)
    q0, q1 = matrix_to_quat_wxyz(np.eye(3)), matrix_to_quat_wxyz(rot_z(3.0))
    assert np.allclose(slerp_wxyz(q0, -q1, 1.0), q1, atol=1e-12)  # shorter arc: sign-insensitive


@given(q0=quats, q1=quats, alpha=st.floats(0.0, 1.0))
def test_slerp_has_constant_angular_speed(q0, q1, alpha):
    a, b = np.array(q0) / np.linalg.norm(q0), np.array(q1) / np.linalg.norm(q1)
    q = slerp_wxyz(a, b, alpha)
    angle = lambda x, y: 2 * np.arccos(min(1.0, abs(float(x @ y))))
    assert angle(a, q) == pytest.approx(alpha * angle(a, b), abs=1e-6)


def test_bad_transforms_and_quaternions_raise():
    with pytest.raises(GeometryError, match="not orthonormal"):
        T_from_R_t(np.diag([1.0, 2.0, 1.0]), [0.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match="reflection"):
        T_from_R_t(np.diag([1.0, 1.0, -1.0]), [0.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match="last row"):
        invert(np.ones((4, 4)))
    with pytest.raises(GeometryError, match="quaternion"):
        quat_wxyz_to_matrix([0.0, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------ alignment
def test_alignment_maps_anchors_exactly_when_lengths_match():
    Xs, Xe = np.array([0.1, 0.2, 0.0]), np.array([0.4, 0.2, 0.1])
    Xapp = np.array([1.0, -0.5, 0.8])
    d = (Xe - Xs) / np.linalg.norm(Xe - Xs)
    direction = rot_z(1.1) @ d
    Xterm = Xapp + np.linalg.norm(Xe - Xs) * direction
    result = align_two_anchors(Xs, Xe, Xapp, Xterm)
    T = result.T_scene_stored
    assert np.allclose(transform_points(T, Xs), Xapp, atol=1e-12)
    assert np.allclose(transform_points(T, Xe), Xterm, atol=1e-12)
    assert result.end_error_m < 1e-12
    assert result.length_ratio == pytest.approx(1.0) and result.length_mismatch_m == pytest.approx(0.0, abs=1e-12)
    # A pure yaw between the directions is recovered as that yaw: world up stays up.
    assert np.allclose(T[:3, :3], rot_z(1.1), atol=1e-12)
    assert not result.degenerate


def test_alignment_reports_length_mismatch_instead_of_scaling():
    result = align_two_anchors([0, 0, 0], [0.2, 0, 0], [1, 1, 0], [1, 1.3, 0])
    assert result.stored_length_m == pytest.approx(0.2)
    assert result.scene_length_m == pytest.approx(0.3)
    assert result.length_ratio == pytest.approx(1.5)
    assert result.length_mismatch_m == pytest.approx(0.1)
    assert result.end_error_m == pytest.approx(0.1)
    R = result.T_scene_stored[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)  # rigid: no scale in the rotation block
    assert np.allclose(transform_points(result.T_scene_stored, [0.2, 0, 0]), [1, 1.2, 0])


@given(src=st.tuples(vectors, vectors), dst=st.tuples(vectors, vectors))
def test_alignment_turns_direction_and_keeps_up_as_far_as_possible(src, dst):
    Xs, Xe = map(np.array, src)
    Xa, Xt = map(np.array, dst)
    if min(np.linalg.norm(Xe - Xs), np.linalg.norm(Xt - Xa)) < 1e-3:
        return
    result = align_two_anchors(Xs, Xe, Xa, Xt)
    R = result.T_scene_stored[:3, :3]
    a_s = (Xe - Xs) / np.linalg.norm(Xe - Xs)
    a_t = (Xt - Xa) / np.linalg.norm(Xt - Xa)
    assert np.allclose(R @ a_s, a_t, atol=1e-9)
    assert np.allclose(transform_points(result.T_scene_stored, Xs), Xa, atol=1e-9)
    if not result.degenerate:
        # No rotation about a_t could bring world up closer to where R puts it.
        up = np.array([0.0, 0.0, 1.0])
        best = float(up @ (R @ up))
        for angle in np.linspace(0.0, 2 * np.pi, 13):
            c, s = np.cos(angle), np.sin(angle)
            Kx = np.array([[0, -a_t[2], a_t[1]], [a_t[2], 0, -a_t[0]], [-a_t[1], a_t[0], 0]])
            roll = np.eye(3) + s * Kx + (1 - c) * Kx @ Kx
            assert up @ (roll @ R @ up) <= best + 1e-9


def test_horizontal_directions_keep_up_exactly():
    result = align_two_anchors([0, 0, 0], [1, 0, 0], [0, 0, 0.5], [0, -2, 0.5])
    R = result.T_scene_stored[:3, :3]
    assert np.allclose(R @ [0, 0, 1], [0, 0, 1], atol=1e-12)
    assert np.allclose(R, rot_z(-np.pi / 2), atol=1e-12)


def test_yaw_only_rotates_about_world_z():
    # Stored stroke goes down-and-forward; the scene stroke is level and to the left.
    Xs, Xe = np.array([0.0, 0.0, 0.3]), np.array([0.3, 0.0, 0.0])
    Xa, Xt = np.array([0.5, 0.5, 0.2]), np.array([0.5, 0.9, 0.2])
    result = align_two_anchors(Xs, Xe, Xa, Xt, yaw_only=True)
    R = result.T_scene_stored[:3, :3]
    assert result.yaw_only and not result.degenerate
    assert np.allclose(R, rot_z(np.pi / 2), atol=1e-12)
    assert np.allclose(transform_points(result.T_scene_stored, Xs), Xa, atol=1e-12)
    # The end anchor keeps its drop of 0.3 m: the rigid yaw cannot level it.
    end = transform_points(result.T_scene_stored, Xe)
    assert np.allclose(end, [0.5, 0.8, -0.1], atol=1e-12)
    assert result.end_error_m == pytest.approx(np.hypot(0.1, 0.3))
    full = align_two_anchors(Xs, Xe, Xa, Xt)
    assert full.end_error_m < result.end_error_m


def test_vertical_directions_are_flagged_degenerate():
    down = align_two_anchors([0, 0, 1], [0, 0, 0], [1, 1, 1], [1, 1, 0.5])
    assert down.degenerate
    assert np.allclose(down.T_scene_stored[:3, :3], np.eye(3), atol=1e-12)  # shortest arc: none needed
    assert np.allclose(transform_points(down.T_scene_stored, [0, 0, 1]), [1, 1, 1])
    flipped = align_two_anchors([0, 0, 0], [0, 0, 1], [0, 0, 0], [0, 0, -1])
    assert flipped.degenerate
    assert np.allclose(flipped.T_scene_stored[:3, :3] @ [0, 0, 1], [0, 0, -1], atol=1e-12)
    yaw = align_two_anchors([0, 0, 1], [0, 0, 0], [1, 1, 1], [2, 1, 1], yaw_only=True)
    assert yaw.degenerate and np.allclose(yaw.T_scene_stored[:3, :3], np.eye(3))


def test_coincident_anchors_raise():
    with pytest.raises(GeometryError, match="stored anchors coincide"):
        align_two_anchors([0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 0, 0])
    with pytest.raises(GeometryError, match="scene anchors coincide"):
        align_two_anchors([0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 0, 0])


@pytest.mark.parametrize(
    ("T", "match"),
    [
        (np.eye(3), "4x4"),
        (np.full((4, 4), np.nan), "4x4"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
        (np.diag([1.0, 1.0, 1.03, 1.0]), "not orthonormal"),
        (np.vstack([np.eye(4)[:3], [0.0, 0.0, 0.1, 1.0]]), "last row"),
    ],
)
def test_rigid_transform_names_what_is_wrong(T, match):
    with pytest.raises(GeometryError, match=f"pose.*{match}|{match}"):
        se3.rigid_transform(T, "pose")


def test_rigid_transform_returns_a_float_copy():
    T = np.eye(4, dtype=np.float32)
    out = se3.rigid_transform(T)
    assert out.dtype == np.float64 and out is not T


def test_quaternion_helpers_agree_with_the_matrices():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q1, q2 = rng.normal(size=4), rng.normal(size=4)
        q1, q2 = q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2)
        product = se3.quat_wxyz_multiply(q1, q2)
        np.testing.assert_allclose(se3.quat_wxyz_to_matrix(product),
                                   se3.quat_wxyz_to_matrix(q1) @ se3.quat_wxyz_to_matrix(q2), atol=1e-12)
        d = rng.normal(size=3)
        R = se3.quat_wxyz_to_matrix(se3.quat_wxyz_from_z_to(d))
        np.testing.assert_allclose(R @ [0.0, 0.0, 1.0], d / np.linalg.norm(d), atol=1e-12)
    np.testing.assert_allclose(se3.quat_wxyz_to_matrix(se3.quat_wxyz_from_z_to([0, 0, -2.0])) @ [0, 0, 1.0], [0, 0, -1.0])
    np.testing.assert_allclose(se3.quat_wxyz_to_matrix(se3.quat_wxyz_about_z(0.3))[:2, :2],
                               [[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]], atol=1e-12)


def test_nearest_rotation_projects_a_noisy_rotation_back():
    R = se3.quat_wxyz_to_matrix([0.9, 0.1, -0.3, 0.2])
    noisy = R + 1e-4 * np.random.default_rng(0).normal(size=(3, 3))
    out = se3.nearest_rotation(noisy)
    se3.rotation_matrix(out)
    assert np.abs(out - R).max() < 1e-3
    assert np.linalg.det(se3.nearest_rotation(np.diag([1.0, 1.0, -1.0]))) > 0


def test_rotation_angle_between_poses_is_the_relative_turn():
    from zerodex.geometry.se3 import rotation_angle_rad

    T_a = np.eye(4)
    T_a[:3, :3] = quat_wxyz_to_matrix(np.array([np.cos(0.2), np.sin(0.2), 0.0, 0.0]))  # 0.4 rad about x
    T_b = T_a.copy()
    T_b[:3, :3] = T_a[:3, :3] @ quat_wxyz_to_matrix(np.array([np.cos(0.75), 0.0, 0.0, np.sin(0.75)]))  # then 1.5 rad
    assert rotation_angle_rad(T_a, T_b) == pytest.approx(1.5, abs=1e-9)
    assert rotation_angle_rad(T_b, T_a) == pytest.approx(1.5, abs=1e-9)
    assert rotation_angle_rad(T_a, T_a) == pytest.approx(0.0, abs=1e-7)
