"""Multi-view triangulation of one 3D point: normalized linear DLT, then Gauss-Newton on the
reprojection error, with a cheirality check and per-view reprojection errors.

Pixels are undistorted first (`Camera.undistort_pixels`), so every error here is measured in the
ideal pinhole image of each camera (same K, no distortion).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import GeometryError

#: Relative size of the second-smallest singular value of the DLT system below which the views
#: do not constrain the point (all rays parallel, or every camera at the same centre).
DEGENERATE_SINGULAR_RATIO = 1e-10
#: |w| of the homogeneous solution, relative to its norm, below which the point is at infinity.
POINT_AT_INFINITY_W = 1e-12
#: Gauss-Newton stops when a step lowers the squared reprojection error by less than this fraction.
RELATIVE_COST_TOLERANCE = 1e-10


@dataclass(frozen=True)
class Triangulation:
    """One triangulated point and how well it explains each view.

    point_world: (3,) float64 metres, world frame.
    camera_names: the views used, in the order given.
    reprojection_errors_px: (N,) float64 distance between the (undistorted) observation and the
        projection of `point_world` in each view, pixels of the ideal pinhole image.
    depths_m: (N,) float64 z of the point in each camera frame.
    in_front: (N,) bool, depth above each camera's near limit.
    refined: whether the nonlinear refinement ran; iterations: Gauss-Newton steps taken;
    converged: the refinement met its tolerance (True when it did not run).
    """

    point_world: np.ndarray
    camera_names: tuple[str, ...]
    reprojection_errors_px: np.ndarray
    depths_m: np.ndarray
    in_front: np.ndarray
    refined: bool
    iterations: int
    converged: bool

    @property
    def all_in_front(self) -> bool:
        return bool(np.all(self.in_front))

    @property
    def rms_error_px(self) -> float:
        return float(np.sqrt(np.mean(self.reprojection_errors_px**2)))

    @property
    def max_error_px(self) -> float:
        return float(np.max(self.reprojection_errors_px))


def triangulate(
    cameras: Sequence[Camera],
    uv_px: np.ndarray,
    *,
    refine: bool = True,
    require_in_front: bool = True,
    max_iterations: int = 20,
) -> Triangulation:
    """Triangulate one point seen at (N, 2) distorted pixels `uv_px` by the N `cameras` (N >= 2).

    Normalized linear DLT, then (with `refine`) Gauss-Newton on the reprojection error.
    With `require_in_front`, a point behind any of the cameras raises `GeometryError`; otherwise
    the result says so in `in_front`. Degenerate views (parallel rays, no baseline) raise
    `GeometryError`.
    """
    cams = tuple(cameras)
    if len(cams) < 2:
        raise GeometryError(f"triangulation needs at least two views, got {len(cams)}")
    uv = np.asarray(uv_px, dtype=np.float64)
    if uv.shape != (len(cams), 2):
        raise GeometryError(f"triangulation: uv_px must have shape ({len(cams)}, 2), got {uv.shape}")
    for cam, row in zip(cams, uv):
        if not np.all(np.isfinite(row)):
            raise GeometryError(f"triangulation: camera '{cam.name}': observation is not finite: {row.tolist()}")
    uv_ideal = np.concatenate([cam.undistort_pixels(row) for cam, row in zip(cams, uv)], axis=0)
    P = np.stack([cam.projection_matrix for cam in cams])
    sizes = np.array([[cam.width, cam.height] for cam in cams], dtype=np.float64)
    point = triangulate_dlt(P, uv_ideal, image_sizes_px=sizes)
    iterations, converged = 0, True
    if refine:
        point, iterations, converged = refine_point(P, uv_ideal, point, max_iterations=max_iterations)
    errors, depths = reprojection_errors(P, uv_ideal, point)
    near = np.array([cam.near_m for cam in cams])
    in_front = depths > near
    if require_in_front and not np.all(in_front):
        behind = [f"'{c.name}' (depth {d:+.3f} m)" for c, d, ok in zip(cams, depths, in_front) if not ok]
        raise GeometryError(f"triangulated point {np.round(point, 4).tolist()} is behind camera {', '.join(behind)}")
    return Triangulation(
        point_world=point,
        camera_names=tuple(c.name for c in cams),
        reprojection_errors_px=errors,
        depths_m=depths,
        in_front=in_front,
        refined=refine,
        iterations=iterations,
        converged=converged,
    )


def triangulate_dlt(
    projection_matrices: np.ndarray, uv_px: np.ndarray, *, image_sizes_px: np.ndarray | None = None
) -> np.ndarray:
    """Linear N-view triangulation with Hartley normalization; returns the (3,) world point.

    projection_matrices: (N, 3, 4) `K [R | t]` of ideal pinholes; uv_px: (N, 2) undistorted pixels.
    Each view's pixels are mapped by a similarity to roughly [-1, 1] (centre of the image at 0,
    half-diagonal at sqrt 2; from `image_sizes_px` (N, 2) when given, else from the observations),
    the world by a similarity centring the camera centres at unit RMS distance; every row of the
    linear system is scaled to unit norm. The smallest right singular vector solves it.
    """
    P = np.asarray(projection_matrices, dtype=np.float64)
    uv = np.asarray(uv_px, dtype=np.float64)
    n = P.shape[0]
    if P.shape != (n, 3, 4) or uv.shape != (n, 2) or n < 2:
        raise GeometryError(f"DLT needs (N, 3, 4) matrices and (N, 2) pixels with N >= 2, got {P.shape} and {uv.shape}")
    # Image normalization: per view, a similarity T_v with uv' = s_v (uv - c_v).
    if image_sizes_px is not None:
        sizes = np.asarray(image_sizes_px, dtype=np.float64).reshape(n, 2)
        centre = 0.5 * (sizes - 1.0)
        scale = np.sqrt(2.0) / (0.5 * np.hypot(sizes[:, 0], sizes[:, 1]))
    else:
        centre = np.broadcast_to(uv.mean(axis=0), (n, 2))
        spread = np.sqrt(np.mean(np.sum((uv - centre) ** 2, axis=1)))
        scale = np.full(n, np.sqrt(2.0) / max(spread, 1.0))
    uvn = (uv - centre) * scale[:, None]
    Pn = P.copy()
    Pn[:, 0, :] = scale[:, None] * (P[:, 0, :] - centre[:, 0, None] * P[:, 2, :])
    Pn[:, 1, :] = scale[:, None] * (P[:, 1, :] - centre[:, 1, None] * P[:, 2, :])
    # World normalization: X = origin + X' / world_scale, from the camera centres.
    centres = _camera_centres(P)
    origin = centres.mean(axis=0)
    rms = np.sqrt(np.mean(np.sum((centres - origin) ** 2, axis=1)))
    world_scale = 1.0 / rms if rms > 1e-12 else 1.0
    # P [X; 1] = P [origin + X'/s; 1] = P @ D @ [X'; 1], D = [[I/s, origin], [0, 1]].
    D = np.eye(4)
    D[:3, :3] /= world_scale
    D[:3, 3] = origin
    Pw = Pn @ D
    rows = np.concatenate(
        [uvn[:, 0, None] * Pw[:, 2, :] - Pw[:, 0, :], uvn[:, 1, None] * Pw[:, 2, :] - Pw[:, 1, :]], axis=0
    )
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    _, s, vt = np.linalg.svd(rows)
    if s[-2] <= DEGENERATE_SINGULAR_RATIO * s[0]:
        raise GeometryError(
            f"DLT is degenerate: the {n} views do not constrain the point (singular values {np.array2string(s, precision=3)})"
        )
    X_h = vt[-1]
    if abs(X_h[3]) <= POINT_AT_INFINITY_W * np.linalg.norm(X_h):
        raise GeometryError("DLT: the rays are parallel; the point is at infinity")
    return origin + X_h[:3] / X_h[3] / world_scale


def refine_point(
    projection_matrices: np.ndarray,
    uv_px: np.ndarray,
    point_world: np.ndarray,
    *,
    max_iterations: int = 20,
    tolerance_m: float = 1e-12,
) -> tuple[np.ndarray, int, bool]:
    """Gauss-Newton (Levenberg-damped) on the summed squared reprojection error of one point.

    projection_matrices: (N, 3, 4); uv_px: (N, 2) undistorted pixels; point_world: (3,) start.
    Returns (point_world (3,), iterations, converged). A step that increases the cost is retried
    with more damping; convergence is a step shorter than `tolerance_m` times max(1, |X|), or a
    relative decrease of the cost below `RELATIVE_COST_TOLERANCE`.
    """
    P = np.asarray(projection_matrices, dtype=np.float64)
    uv = np.asarray(uv_px, dtype=np.float64)
    M, p4 = P[:, :, :3], P[:, :, 3]
    X = np.asarray(point_world, dtype=np.float64).reshape(3).copy()
    r, J = _residuals_and_jacobian(M, p4, uv, X)
    cost = float(r @ r)
    if not np.isfinite(cost):
        return X, 0, False
    lam = 0.0
    for it in range(1, max_iterations + 1):
        H = J.T @ J
        g = J.T @ r
        step = _solve3(H + lam * np.diag(np.diag(H)) if lam else H, -g)
        if step is None:
            lam = max(10.0 * lam, 1e-6)
            continue
        if float(np.sqrt(step @ step)) <= tolerance_m * max(1.0, float(np.sqrt(X @ X))):
            return X, it, True
        X_new = X + step
        r_new, J_new = _residuals_and_jacobian(M, p4, uv, X_new)
        cost_new = float(r_new @ r_new)
        if not (np.isfinite(cost_new) and cost_new <= cost):
            if np.isfinite(cost_new) and cost_new - cost <= RELATIVE_COST_TOLERANCE * cost:
                return X, it, True  # at the minimum to rounding: the step only adds noise
            lam = max(10.0 * lam, 1e-6)
            if lam > 1e8:
                return X, it, True
            continue
        decrease = cost - cost_new
        X, r, J, cost = X_new, r_new, J_new, cost_new
        lam *= 0.1
        if lam < 1e-9:
            lam = 0.0
        if decrease <= RELATIVE_COST_TOLERANCE * cost_new or cost_new == 0.0:
            return X, it, True
    return X, max_iterations, False


def reprojection_residuals(projection_matrices: np.ndarray, uv_px: np.ndarray, point_world: np.ndarray) -> np.ndarray:
    """(2N,) residuals [u_1 - obs, v_1 - obs, u_2 - obs, ...] of the (3,) point; inf where behind."""
    P = np.asarray(projection_matrices, dtype=np.float64)
    h = P[:, :, :3] @ np.asarray(point_world, dtype=np.float64) + P[:, :, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = h[:, :2] / h[:, 2:3]
    res = proj - np.asarray(uv_px, dtype=np.float64)
    res[h[:, 2] <= 0] = np.inf
    return res.reshape(-1)


def reprojection_jacobian(projection_matrices: np.ndarray, point_world: np.ndarray) -> np.ndarray:
    """(2N, 3) analytic Jacobian of `reprojection_residuals` with respect to the world point.

    With h = P [X; 1]: d(h0/h2)/dX = (P0 h2 - P2 h0) / h2^2, likewise for h1 (P rows without the last column).
    """
    P = np.asarray(projection_matrices, dtype=np.float64)
    M = P[:, :, :3]
    h = M @ np.asarray(point_world, dtype=np.float64) + P[:, :, 3]
    h2 = h[:, 2:3]
    du = (M[:, 0, :] * h2 - M[:, 2, :] * h[:, 0:1]) / h2**2
    dv = (M[:, 1, :] * h2 - M[:, 2, :] * h[:, 1:2]) / h2**2
    return np.stack([du, dv], axis=1).reshape(-1, 3)


def reprojection_errors(
    projection_matrices: np.ndarray, uv_px: np.ndarray, point_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-view pixel errors (N,) and depths (N,) of the (3,) point; the error is inf where behind.

    The depth is the camera-frame z, exact for `K [R | t]` matrices with K[2, 2] = 1.
    """
    P = np.asarray(projection_matrices, dtype=np.float64)
    h = P[:, :, :3] @ np.asarray(point_world, dtype=np.float64) + P[:, :, 3]
    depth = h[:, 2].copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.linalg.norm(h[:, :2] / h[:, 2:3] - np.asarray(uv_px, dtype=np.float64), axis=1)
    err[depth <= 0] = np.inf
    return err, depth


def _residuals_and_jacobian(
    M: np.ndarray, p4: np.ndarray, uv: np.ndarray, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (2N,) and their Jacobian (2N, 3) at X for P = [M | p4]; inf residuals where behind."""
    h = M @ X + p4
    h2 = h[:, 2:3]
    proj = h[:, :2] / h2
    res = proj - uv
    res[h[:, 2] <= 0] = np.inf
    inv = 1.0 / h2
    du = (M[:, 0, :] - M[:, 2, :] * proj[:, 0:1]) * inv
    dv = (M[:, 1, :] - M[:, 2, :] * proj[:, 1:2]) * inv
    J = np.empty((2 * M.shape[0], 3))
    J[0::2] = du
    J[1::2] = dv
    return res.reshape(-1), J


def _solve3(A: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """Solution of the 3x3 system A x = b by Cramer's rule, or None when A is (nearly) singular."""
    (a, b_, c), (d, e, f), (g, h, i) = A.tolist()
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b_ * co1 + c * co2
    scale = max(abs(a), abs(b_), abs(c), abs(d), abs(e), abs(f), abs(g), abs(h), abs(i))
    if not np.isfinite(det) or abs(det) <= 1e-14 * scale**3:
        return None
    inv = np.array(
        [
            [co0, c * h - b_ * i, b_ * f - c * e],
            [co1, a * i - c * g, c * d - a * f],
            [co2, b_ * g - a * h, a * e - b_ * d],
        ]
    )
    return (inv @ b) / det


def _camera_centres(projection_matrices: np.ndarray) -> np.ndarray:
    """(N, 3) centres C with P [C; 1] = 0, from P = [M | p4]: C = -M^-1 p4."""
    M = projection_matrices[:, :, :3]
    p4 = projection_matrices[:, :, 3]
    try:
        return -np.linalg.solve(M, p4[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        raise GeometryError("DLT: a projection matrix has a singular left 3x3 block") from None
