"""Rigid transforms (4x4 `T_a_b`, taking frame-b points to frame a), quaternions in w, x, y, z
order, interpolation, and the two-anchor alignment of a stored tool trajectory onto a scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.geometry.errors import GeometryError

ORTHONORMAL_TOLERANCE = 1e-6
#: Anchor segments shorter than this (metres) have no direction.
MIN_ANCHOR_LENGTH_M = 1e-9
#: Below this sine of the angle to the up axis a direction counts as vertical (roll / yaw undefined).
VERTICAL_SIN = 1e-6


@dataclass(frozen=True)
class AnchorAlignment:
    """The rigid transform taking stored anchors (Xs, Xe) onto scene points (Xapp, Xterm).

    T_scene_stored: 4x4, maps Xs exactly onto Xapp and the direction Xs->Xe onto Xapp->Xterm
        (onto its horizontal part only, when `yaw_only`). No scaling is ever applied.
    stored_length_m = |Xe - Xs|, scene_length_m = |Xterm - Xapp|;
    length_ratio = scene / stored, length_mismatch_m = scene - stored.
    end_error_m: |T_scene_stored Xe - Xterm|, what the rigid map leaves between the end anchors.
    yaw_only: rotation restricted to world-z yaw.
    degenerate: a direction is vertical, so the up-keeping roll (or, yaw-only, the yaw) is not
        determined by the anchors; the shortest rotation (or zero yaw) was used.
    """

    T_scene_stored: np.ndarray
    stored_length_m: float
    scene_length_m: float
    length_ratio: float
    length_mismatch_m: float
    end_error_m: float
    yaw_only: bool
    degenerate: bool


def rigid_transform(T: np.ndarray, name: str = "T") -> np.ndarray:
    """(4, 4) float64 copy of `T` once checked to be a rigid transform; GeometryError naming `name`.

    Checked: shape (4, 4), finite, last row [0, 0, 0, 1] (within 1e-9), rotation orthonormal
    within `ORTHONORMAL_TOLERANCE` and of determinant +1. The one validator of 4x4 transforms:
    layers that take a pose call it and re-raise with their own context and error type.
    """
    arr = np.array(T, dtype=np.float64)
    if arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} must be a finite 4x4 rigid transform, got shape {arr.shape}")
    if np.any(np.abs(arr[3] - [0.0, 0.0, 0.0, 1.0]) > 1e-9):
        raise GeometryError(f"{name}: last row must be [0, 0, 0, 1], got {arr[3].tolist()}")
    rotation_matrix(arr[:3, :3], f"{name}'s rotation")
    return arr


def rotation_matrix(R: np.ndarray, name: str = "R") -> np.ndarray:
    """(3, 3) float64 copy of `R` once checked to be a rotation (orthonormal, determinant +1)."""
    arr = np.array(R, dtype=np.float64)
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} must be a finite 3x3 rotation, got shape {arr.shape}")
    err = float(np.max(np.abs(arr.T @ arr - np.eye(3))))
    if err > ORTHONORMAL_TOLERANCE:
        raise GeometryError(f"{name} is not orthonormal (max |R^T R - I| = {err:.1e})")
    if np.linalg.det(arr) < 0:
        raise GeometryError(f"{name} has determinant -1 (a reflection)")
    return arr


def T_from_R_t(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 rigid transform from a (3, 3) rotation and a (3,) translation (checked orthonormal, det +1)."""
    R = _rotation(R, "R")
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise GeometryError(f"translation must be a finite 3-vector, got {t.tolist()}")
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def compose(*transforms: np.ndarray) -> np.ndarray:
    """T_a_b @ T_b_c @ ... : the product of 4x4 transforms, left to right (identity for none)."""
    out = np.eye(4)
    for T in transforms:
        out = out @ _transform(T)
    return out


def invert(T_a_b: np.ndarray) -> np.ndarray:
    """T_b_a from T_a_b, in closed form (R^T, -R^T t)."""
    T = _transform(T_a_b)
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def transform_points(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """(N, 3) points in frame b -> (N, 3) in frame a; a (3,) point gives a (3,) point."""
    T = _transform(T_a_b)
    pts = np.asarray(points_b, dtype=np.float64)
    if pts.shape[-1:] != (3,) or pts.ndim > 2:
        raise GeometryError(f"points must have shape (N, 3) or (3,), got {pts.shape}")
    return pts @ T[:3, :3].T + T[:3, 3]


def quat_wxyz_to_matrix(q_wxyz: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a quaternion given as (w, x, y, z); it is normalized first."""
    q = np.asarray(q_wxyz, dtype=np.float64).reshape(-1)
    norm = np.linalg.norm(q) if q.shape == (4,) else 0.0
    if q.shape != (4,) or not np.isfinite(norm) or norm < 1e-12:
        raise GeometryError(f"quaternion (w, x, y, z) must be a finite non-zero 4-vector, got {q.tolist()}")
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z), w >= 0, of a (3, 3) rotation (Shepperd's branch choice)."""
    R = _rotation(R, "R")
    trace = np.trace(R)
    diag = np.diag(R)
    k = int(np.argmax([trace, *diag]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_wxyz_multiply(q1_wxyz: np.ndarray, q2_wxyz: np.ndarray) -> np.ndarray:
    """(4,) Hamilton product q1 * q2 of (w, x, y, z) quaternions: the rotation q2, then q1."""
    w1, x1, y1, z1 = np.asarray(q1_wxyz, dtype=np.float64).reshape(4)
    w2, x2, y2, z2 = np.asarray(q2_wxyz, dtype=np.float64).reshape(4)
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def quat_wxyz_about_z(angle_rad: float) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z) of a rotation by `angle_rad` about +z."""
    return np.array([np.cos(angle_rad / 2.0), 0.0, 0.0, np.sin(angle_rad / 2.0)])


def quat_wxyz_from_z_to(direction: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z) of the shortest rotation taking +z onto `direction`.

    For `direction` along -z (no unique shortest arc) the half turn about +x.
    """
    d = _vector(direction, "direction")
    norm = float(np.linalg.norm(d))
    if norm < MIN_ANCHOR_LENGTH_M:
        raise GeometryError(f"direction must be non-zero, got {d.tolist()}")
    d = d / norm
    c = float(d[2])
    if c < -1.0 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    w = np.sqrt((1.0 + c) / 2.0)
    q = np.array([w, *(np.cross([0.0, 0.0, 1.0], d) / (2.0 * w))])
    return q / np.linalg.norm(q)


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """(3, 3) rotation nearest to `M` in the Frobenius norm (SVD projection, determinant +1)."""
    arr = np.asarray(M, dtype=np.float64)
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"M must be a finite 3x3 matrix, got shape {arr.shape}")
    u, _, vt = np.linalg.svd(arr)
    out = u @ vt
    if np.linalg.det(out) < 0:
        u[:, -1] *= -1
        out = u @ vt
    return out


def slerp_wxyz(q0_wxyz: np.ndarray, q1_wxyz: np.ndarray, alpha: float | np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit quaternions (w, x, y, z) along the shorter arc.

    alpha 0 gives q0, 1 gives q1 (up to sign); an array of K alphas gives (K, 4).
    """
    q0 = _unit_quat(q0_wxyz)
    q1 = _unit_quat(q1_wxyz)
    a = np.asarray(alpha, dtype=np.float64)
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    dot = min(dot, 1.0)
    theta = np.arccos(dot)
    if theta < 1e-8:
        out = (1.0 - a)[..., None] * q0 + a[..., None] * q1
    else:
        s = np.sin(theta)
        out = (np.sin((1.0 - a) * theta) / s)[..., None] * q0 + (np.sin(a * theta) / s)[..., None] * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def rotation_angle_rad(T_a: np.ndarray, T_b: np.ndarray) -> float:
    """The angle (rad, 0..pi) of the rotation between two poses' (or rotations') orientations."""
    R = np.asarray(T_a, dtype=np.float64)[:3, :3].T @ np.asarray(T_b, dtype=np.float64)[:3, :3]
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def interpolate(T0: np.ndarray, T1: np.ndarray, alpha: float | np.ndarray) -> np.ndarray:
    """Interpolate two poses: slerp on rotation, linear on translation.

    alpha 0 gives T0, 1 gives T1; a scalar gives (4, 4), an array of K alphas (K, 4, 4).
    """
    A, B = _transform(T0), _transform(T1)
    a = np.asarray(alpha, dtype=np.float64)
    q = slerp_wxyz(matrix_to_quat_wxyz(A[:3, :3]), matrix_to_quat_wxyz(B[:3, :3]), a)
    qs = q.reshape(-1, 4)
    out = np.tile(np.eye(4), (qs.shape[0], 1, 1))
    out[:, :3, :3] = [quat_wxyz_to_matrix(qi) for qi in qs]
    a_flat = a.reshape(-1, 1)
    out[:, :3, 3] = (1.0 - a_flat) * A[:3, 3] + a_flat * B[:3, 3]
    return out[0] if a.ndim == 0 else out.reshape(*a.shape, 4, 4)


def align_two_anchors(
    start_stored: np.ndarray,
    end_stored: np.ndarray,
    approach_scene: np.ndarray,
    terminal_scene: np.ndarray,
    *,
    up: np.ndarray = (0.0, 0.0, 1.0),
    yaw_only: bool = False,
) -> AnchorAlignment:
    """Rigid transform taking stored anchors (Xs, Xe) onto scene points (Xapp, Xterm).

    Translation: Xs lands exactly on Xapp. Rotation: the direction Xs->Xe turns onto Xapp->Xterm,
    and of all rotations that do so, the one that keeps the `up` axis most upright (its roll
    about the direction puts the stored up-component onto the scene's). With `yaw_only` the
    rotation is about `up` alone, turning the horizontal part of Xs->Xe onto that of
    Xapp->Xterm. Lengths are never scaled: the mismatch is reported in the result.
    """
    Xs, Xe, Xa, Xt = (_vector(v, name) for v, name in (
        (start_stored, "start_stored"), (end_stored, "end_stored"),
        (approach_scene, "approach_scene"), (terminal_scene, "terminal_scene"),
    ))
    z = _vector(up, "up")
    if np.linalg.norm(z) < 1e-12:
        raise GeometryError("alignment: the up axis is zero")
    z = z / np.linalg.norm(z)
    d_s, d_t = Xe - Xs, Xt - Xa
    len_s, len_t = float(np.linalg.norm(d_s)), float(np.linalg.norm(d_t))
    if len_s < MIN_ANCHOR_LENGTH_M:
        raise GeometryError(f"alignment: stored anchors coincide (|Xe - Xs| = {len_s:.3g} m)")
    if len_t < MIN_ANCHOR_LENGTH_M:
        raise GeometryError(f"alignment: scene anchors coincide (|Xterm - Xapp| = {len_t:.3g} m)")
    a_s, a_t = d_s / len_s, d_t / len_t
    degenerate = False
    if yaw_only:
        h_s, h_t = a_s - (a_s @ z) * z, a_t - (a_t @ z) * z
        if np.linalg.norm(h_s) < VERTICAL_SIN or np.linalg.norm(h_t) < VERTICAL_SIN:
            R, degenerate = np.eye(3), True
        else:
            h_s, h_t = h_s / np.linalg.norm(h_s), h_t / np.linalg.norm(h_t)
            angle = np.arctan2(np.cross(h_s, h_t) @ z, h_s @ h_t)
            R = rotation_about(z, angle)
    else:
        b_s, b_t = z - (z @ a_s) * a_s, z - (z @ a_t) * a_t
        if np.linalg.norm(b_s) < VERTICAL_SIN or np.linalg.norm(b_t) < VERTICAL_SIN:
            R, degenerate = shortest_arc(a_s, a_t), True
        else:
            b_s, b_t = b_s / np.linalg.norm(b_s), b_t / np.linalg.norm(b_t)
            B_s = np.stack([a_s, b_s, np.cross(a_s, b_s)], axis=1)
            B_t = np.stack([a_t, b_t, np.cross(a_t, b_t)], axis=1)
            R = B_t @ B_s.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = Xa - R @ Xs
    end_error = float(np.linalg.norm(R @ Xe + T[:3, 3] - Xt))
    return AnchorAlignment(
        T_scene_stored=T,
        stored_length_m=len_s,
        scene_length_m=len_t,
        length_ratio=len_t / len_s,
        length_mismatch_m=len_t - len_s,
        end_error_m=end_error,
        yaw_only=yaw_only,
        degenerate=degenerate,
    )


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by `angle` (rad, right hand) about the unit `axis` (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of least angle taking the unit vector a onto the unit vector b."""
    axis = np.cross(a, b)
    s, c = float(np.linalg.norm(axis)), float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Opposite: half a turn about any axis perpendicular to a.
        helper = np.eye(3)[int(np.argmin(np.abs(a)))]
        perp = np.cross(a, helper)
        return rotation_about(perp / np.linalg.norm(perp), np.pi)
    return rotation_about(axis / s, float(np.arctan2(s, c)))


def _transform(T: np.ndarray) -> np.ndarray:
    arr = np.asarray(T, dtype=np.float64)
    if arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"a rigid transform must be a finite 4x4 matrix, got shape {arr.shape}")
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0]):
        raise GeometryError(f"a rigid transform's last row must be [0, 0, 0, 1], got {arr[3].tolist()}")
    return arr


def _rotation(R: np.ndarray, name: str) -> np.ndarray:
    return rotation_matrix(R, name)


def _vector(v: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} must be a finite 3-vector, got {np.asarray(v).tolist()}")
    return arr


def _unit_quat(q: np.ndarray) -> np.ndarray:
    arr = np.asarray(q, dtype=np.float64).reshape(-1)
    norm = np.linalg.norm(arr) if arr.shape == (4,) else 0.0
    if arr.shape != (4,) or not np.isfinite(norm) or norm < 1e-12:
        raise GeometryError(f"quaternion (w, x, y, z) must be a finite non-zero 4-vector, got {arr.tolist()}")
    return arr / norm
