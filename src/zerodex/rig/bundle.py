"""Bundle adjustment of a camera rig over ChArUco board views: camera poses, board poses and
(optionally) intrinsics refined together by nonlinear least squares on pixel residuals (Levenberg-Marquardt with a Huber
loss; the Jacobian's block structure, each corner depending on one camera and one placement,
makes it cheap to build).

Frames: every camera pose is `T_cam_ref` (the reference camera's frame is the gauge, its pose
fixed to the identity); every board placement is `T_ref_board`. Distortion is OpenCV's
k1 k2 p1 p2 [k3] model, as many coefficients as the camera's initial `dist` holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from zerodex.rig.errors import RigCalibrationError


@dataclass(frozen=True, eq=False)
class Observation:
    """Board corners seen by camera `camera` (index) in placement `frame` (index):
    points_board_m (K, 3) and their detected pixels uv_px (K, 2)."""

    camera: int
    frame: int
    points_board_m: np.ndarray
    uv_px: np.ndarray


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics of one camera: K (3x3, no skew) and OpenCV dist (0, 4 or 5 values)."""

    K: np.ndarray
    dist: np.ndarray


@dataclass(frozen=True, eq=False)
class BundleResult:
    """Refined values: T_cam_ref (C, 4, 4), T_ref_board (F, 4, 4), intrinsics per camera, and the
    pixel residuals (N, 2) of every corner in observation order (`observation_of_point` (N,))."""

    T_cam_ref: np.ndarray
    T_ref_board: np.ndarray
    cameras: tuple[CameraModel, ...]
    residuals_px: np.ndarray
    observation_of_point: np.ndarray
    cost: float
    iterations: int
    success: bool
    message: str

    def rms_px(self, mask: np.ndarray | None = None) -> float:
        r = self.residuals_px if mask is None else self.residuals_px[mask]
        return float(np.sqrt(np.mean(np.sum(r * r, axis=1)))) if len(r) else float("nan")


def bundle_adjust(
    T_cam_ref: np.ndarray,
    T_ref_board: np.ndarray,
    cameras: list[CameraModel] | tuple[CameraModel, ...],
    observations: list[Observation],
    reference: int,
    refine_intrinsics: bool = True,
    loss: str = "huber",
    loss_scale_px: float = 1.0,
    max_evaluations: int = 200,
) -> BundleResult:
    """Refine every camera pose but `reference`'s, every board pose, and (with `refine_intrinsics`)
    fx, fy, cx, cy and the distortion coefficients of every camera, from the observations."""
    n_cam, n_frame = len(cameras), int(T_ref_board.shape[0])
    if not observations:
        raise RigCalibrationError("bundle adjustment: no observations")
    n_dist = [int(c.dist.size) for c in cameras]
    cam_pose_slot = {}
    col = 0
    for c in range(n_cam):
        if c != reference:
            cam_pose_slot[c] = col
            col += 6
    frame_slot = {}
    for f in range(n_frame):
        frame_slot[f] = col
        col += 6
    intr_slot = {}
    if refine_intrinsics:
        for c in range(n_cam):
            intr_slot[c] = col
            col += 4 + n_dist[c]
    n_params = col

    # flattened per-point arrays
    obs_cam = np.concatenate([np.full(len(o.uv_px), o.camera) for o in observations])
    obs_frame = np.concatenate([np.full(len(o.uv_px), o.frame) for o in observations])
    obs_index = np.concatenate([np.full(len(o.uv_px), i) for i, o in enumerate(observations)])
    X = np.concatenate([o.points_board_m for o in observations]).astype(np.float64)
    uv = np.concatenate([o.uv_px for o in observations]).astype(np.float64)
    n_pts = len(uv)

    x0 = np.zeros(n_params)
    for c, s in cam_pose_slot.items():
        x0[s : s + 6] = _pose_to_vec(T_cam_ref[c])
    for f, s in frame_slot.items():
        x0[s : s + 6] = _pose_to_vec(T_ref_board[f])
    for c, s in intr_slot.items():
        K = cameras[c].K
        x0[s : s + 4] = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
        x0[s + 4 : s + 4 + n_dist[c]] = cameras[c].dist

    max_dist = max(n_dist + [0])
    fixed_intr = np.zeros((n_cam, 4 + max_dist))
    for c in range(n_cam):
        K = cameras[c].K
        fixed_intr[c, :4] = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
        fixed_intr[c, 4 : 4 + n_dist[c]] = cameras[c].dist

    def unpack(x: np.ndarray):
        R_c = np.tile(np.eye(3), (n_cam, 1, 1))
        t_c = np.zeros((n_cam, 3))
        for c, s in cam_pose_slot.items():
            R_c[c] = Rotation.from_rotvec(x[s : s + 3]).as_matrix()
            t_c[c] = x[s + 3 : s + 6]
        if reference >= 0:
            R_c[reference] = T_cam_ref[reference][:3, :3]
            t_c[reference] = T_cam_ref[reference][:3, 3]
        fs = np.array([frame_slot[f] for f in range(n_frame)])
        R_f = Rotation.from_rotvec(x[fs[:, None] + np.arange(3)]).as_matrix().reshape(n_frame, 3, 3)
        t_f = x[fs[:, None] + np.arange(3, 6)]
        intr = fixed_intr.copy()
        for c, s in intr_slot.items():
            intr[c, : 4 + n_dist[c]] = x[s : s + 4 + n_dist[c]]
        return R_c, t_c, R_f, t_f, intr

    def residuals(x: np.ndarray) -> np.ndarray:
        R_c, t_c, R_f, t_f, intr = unpack(x)
        p_ref = np.einsum("nij,nj->ni", R_f[obs_frame], X) + t_f[obs_frame]
        p_cam = np.einsum("nij,nj->ni", R_c[obs_cam], p_ref) + t_c[obs_cam]
        return (project_cam(p_cam, intr[obs_cam]) - uv).ravel()

    # The Jacobian by forward differences, one residual evaluation per group of columns that share no
    # rows (the k-th pose parameter of every camera, of every placement, the j-th intrinsic of every
    # camera): 12 + 4 + k evaluations whatever the number of cameras and placements.
    groups: list[list[tuple[int, np.ndarray]]] = []
    point_rows = {("cam", c): np.flatnonzero(obs_cam == c) for c in range(n_cam)}
    point_rows.update({("frame", f): np.flatnonzero(obs_frame == f) for f in range(n_frame)})
    for k in range(6):
        groups.append([(s + k, point_rows[("cam", c)]) for c, s in cam_pose_slot.items()])
        groups.append([(s + k, point_rows[("frame", f)]) for f, s in frame_slot.items()])
    for k in range(4 + max_dist):
        groups.append([(s + k, point_rows[("cam", c)]) for c, s in intr_slot.items() if k < 4 + n_dist[c]])
    groups = [g for g in groups if g]

    def jacobian(x: np.ndarray) -> np.ndarray:
        r0 = residuals(x)
        J = np.zeros((2 * n_pts, n_params))
        for group in groups:
            cols = np.array([col for col, _ in group])
            h = 1e-6 * np.maximum(1.0, np.abs(x[cols]))
            xh = x.copy()
            xh[cols] += h
            dr = (residuals(xh) - r0).reshape(-1, 2)
            for (col, pts), step in zip(group, h):
                J[2 * pts, col] = dr[pts, 0] / step
                J[2 * pts + 1, col] = dr[pts, 1] / step
        return J

    sol = levenberg_marquardt(residuals, jacobian, x0, loss_scale_px if loss == "huber" else None, max_evaluations)
    R_c, t_c, R_f, t_f, intr = unpack(sol.x)
    T_c = np.tile(np.eye(4), (n_cam, 1, 1))
    T_c[:, :3, :3], T_c[:, :3, 3] = R_c, t_c
    T_f = np.tile(np.eye(4), (n_frame, 1, 1))
    T_f[:, :3, :3], T_f[:, :3, 3] = R_f, t_f
    models = []
    for c in range(n_cam):
        K = np.array([[intr[c, 0], 0.0, intr[c, 2]], [0.0, intr[c, 1], intr[c, 3]], [0.0, 0.0, 1.0]])
        models.append(CameraModel(K, intr[c, 4 : 4 + n_dist[c]].copy()))
    res = residuals(sol.x).reshape(-1, 2)
    return BundleResult(T_c, T_f, tuple(models), res, obs_index, float(sol.cost), int(sol.nfev), bool(sol.success), str(sol.message))


@dataclass(frozen=True)
class _Solution:
    x: np.ndarray
    cost: float
    nfev: int
    success: bool
    message: str


def levenberg_marquardt(residuals, jacobian, x0: np.ndarray, huber_px: float | None, max_evaluations: int = 200,
                        rtol: float = 1e-10) -> _Solution:
    """Minimise the sum over points of rho(|r_i|) (r_i a point's 2 residuals; rho Huber at `huber_px`,
    or squares when None) by Levenberg-Marquardt on the normal equations, the Huber loss by
    iteratively reweighted least squares. The normal matrix is small (parameters, not points), so
    each step is one Cholesky solve; a dense SVD of the Jacobian (scipy's exact trust region) costs
    far more for the same step."""

    def cost_and_weights(r: np.ndarray):
        norms = np.linalg.norm(r.reshape(-1, 2), axis=1)
        if huber_px is None:
            return 0.5 * float(np.sum(norms**2)), np.ones_like(norms)
        quad = norms <= huber_px
        cost = np.where(quad, 0.5 * norms**2, huber_px * norms - 0.5 * huber_px**2)
        w = np.where(quad, 1.0, huber_px / np.maximum(norms, 1e-12))
        return float(np.sum(cost)), w

    x = x0.copy()
    r = residuals(x)
    cost, w = cost_and_weights(r)
    lam, nfev = 1e-4, 1
    message, success = "the evaluation budget ran out", False
    while nfev < max_evaluations:
        J = jacobian(x)
        nfev += 1
        wr = np.repeat(w, 2)
        A = J.T @ (J * wr[:, None])
        g = J.T @ (wr * r)
        diag = np.maximum(np.diag(A), 1e-12)
        improved = False
        while nfev < max_evaluations:
            try:
                dx = -np.linalg.solve(A + lam * np.diag(diag), g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            r_new = residuals(x + dx)
            nfev += 1
            cost_new, w_new = cost_and_weights(r_new)
            if cost_new < cost:
                decrease = (cost - cost_new) / max(cost, 1e-300)
                x, r, cost, w = x + dx, r_new, cost_new, w_new
                lam = max(lam / 3.0, 1e-12)
                improved = True
                break
            lam *= 4.0
            if lam > 1e12:
                break
        if not improved:
            message, success = "no step lowers the cost (converged)", True
            break
        if decrease < rtol or np.max(np.abs(dx) / np.maximum(1.0, np.abs(x))) < 1e-12:
            message, success = "the cost stopped decreasing (converged)", True
            break
    return _Solution(x, cost, nfev, success, message)


def project_cam(points_cam: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points -> (N, 2) distorted pixels; intrinsics (N, 4 + k): fx fy cx cy, then
    k of OpenCV's k1 k2 p1 p2 k3 (k = 0, 4 or 5)."""
    z = points_cam[:, 2]
    z = np.where(np.abs(z) < 1e-9, 1e-9, z)
    x, y = points_cam[:, 0] / z, points_cam[:, 1] / z
    n = intrinsics.shape[1] - 4
    d = np.zeros((len(x), 5))
    d[:, : min(n, 5)] = intrinsics[:, 4 : 4 + min(n, 5)]
    k1, k2, p1, p2, k3 = d.T
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([intrinsics[:, 0] * xd + intrinsics[:, 2], intrinsics[:, 1] * yd + intrinsics[:, 3]], axis=1)


def _pose_to_vec(T: np.ndarray) -> np.ndarray:
    return np.concatenate([Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]])
