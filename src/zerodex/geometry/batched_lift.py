"""The robust lift over N points at once: the same pairwise consensus and refinement as
`robust_lift`, vectorised over points with numpy (tracks, calibration checks, thousands of points).

Per point the semantics are `robust_lift`'s, step for step: the views are processed sorted by
name, every pair of observed views seeds a ray-midpoint candidate, the candidates are ranked the
same way (with `min_angle_deg`, the angle criterion while scoring), the winner is refined by the
same Levenberg-damped Gauss-Newton on its inliers (per-point masks, the same stopping rules) and
re-scored up to `MAX_REFINE_ROUNDS` times. Results agree with `robust_lift` to rounding (the sums
run in another order), far below a nanometre.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType

import numpy as np

from zerodex.geometry.camera import REFERENCE_DIAGONAL_PX, Camera
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.rig import Rig
from zerodex.geometry.robust_lift import (
    DEFAULT_EPSILON_PX_AT_640X480,
    DEFAULT_TAU_FRAC,
    MAX_REFINE_ROUNDS,
    REFINE_TOLERANCE_M,
    PARALLEL_SIN,
    LiftResult,
    _pairs,
    _stacked_views,
)
from zerodex.geometry.triangulation import RELATIVE_COST_TOLERANCE

#: Status codes of `BatchLiftResult.status`.
STATUS_OK = 0
STATUS_TOO_FEW_VIEWS = 1
STATUS_NO_PAIR_IN_FRONT = 2
#: Gauss-Newton iterations per refinement round (as `robust_lift`).
REFINE_ITERATIONS = 10
#: Finite stand-in for errors outside the inlier mask, so that multiplying by the mask gives 0.
_FINITE_STAND_IN = 1e300
#: Scoring works on blocks of points whose candidate arrays hold about this many entries.
_BLOCK_ENTRIES = 1 << 18


@dataclass(frozen=True, eq=False)
class BatchLiftResult:
    """Outcome of `robust_lift_batch` for N points seen by V views (arrays are read-only).

    camera_names: (V,) names, in the order of the cameras given (the V axis of every array).
    points_world: (N, 3) float64 metres, world frame; NaN where no point was produced (`status`).
    status: (N,) int8: STATUS_OK, STATUS_TOO_FEW_VIEWS (fewer than two answers) or
        STATUS_NO_PAIR_IN_FRONT (no pair of answers triangulates in front of both cameras).
    observed: (N, V) bool, the view answered; inliers: (N, V) bool, observed and within threshold.
    support: (N,) int64, inliers per point.
    errors_px: (N, V) float64 reprojection error of the point in the ideal image of each view; inf
        where the point is behind the camera, NaN for a null answer or where there is no point.
    thresholds_px: (V,) epsilon scaled to each view's image diagonal.
    seed_pairs: (N, 2) int64 indices into camera_names of the winning pair (first name sorted
        first), -1 where there is no point.
    triangulation_angle_deg: (N,) widest angle between two inlier views' rays at the point (0 with
        fewer than two, or no point).
    """

    camera_names: tuple[str, ...]
    points_world: np.ndarray
    status: np.ndarray
    observed: np.ndarray
    inliers: np.ndarray
    support: np.ndarray
    errors_px: np.ndarray
    thresholds_px: np.ndarray
    seed_pairs: np.ndarray
    triangulation_angle_deg: np.ndarray

    def __post_init__(self) -> None:
        for name in ("points_world", "status", "observed", "inliers", "support", "errors_px", "thresholds_px",
                     "seed_pairs", "triangulation_angle_deg"):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return int(self.points_world.shape[0])

    @property
    def num_views(self) -> int:
        return len(self.camera_names)

    @property
    def ok(self) -> np.ndarray:
        """(N,) bool: a point was produced."""
        return self.status == STATUS_OK

    def accepted(self, tau_frac: float = DEFAULT_TAU_FRAC, min_angle_deg: float = 0.0) -> np.ndarray:
        """(N,) bool, `accepted` per point: support >= tau_frac * V and rays spanning min_angle_deg."""
        if not 0.0 <= tau_frac <= 1.0:
            raise GeometryError(f"tau_frac must be in [0, 1], got {tau_frac}")
        if not 0.0 <= min_angle_deg < 180.0:
            raise GeometryError(f"min_angle_deg must be in [0, 180), got {min_angle_deg}")
        return self.ok & (self.support >= tau_frac * self.num_views) & (self.triangulation_angle_deg >= min_angle_deg)

    def lift_result(self, index: int) -> LiftResult:
        """Point `index` as the `LiftResult` that `robust_lift` returns for it."""
        i = int(index)
        if not -len(self) <= i < len(self):
            raise GeometryError(f"batched lift: point index {index} out of range for {len(self)} points")
        order = sorted(range(self.num_views), key=lambda v: self.camera_names[v])
        observed = [v for v in order if self.observed[i, v]]
        names = [self.camera_names[v] for v in observed]
        null_views = tuple(sorted(self.camera_names[v] for v in order if not self.observed[i, v]))
        thresholds = MappingProxyType(dict(zip(names, self.thresholds_px[observed].tolist())))
        status = int(self.status[i])
        if status != STATUS_OK:
            reason = (
                f"{len(names)} view(s) answered; at least two are needed"
                if status == STATUS_TOO_FEW_VIEWS
                else "no pair of answers triangulates in front of both cameras"
            )
            return LiftResult(
                None, 0, (), tuple(names), null_views, MappingProxyType({}), thresholds,
                len(names), self.num_views, None, False, reason=reason,
            )
        a, b = self.seed_pairs[i]
        return LiftResult(
            point_world=self.points_world[i].copy(),
            support=int(self.support[i]),
            support_views=tuple(self.camera_names[v] for v in observed if self.inliers[i, v]),
            outlier_views=tuple(self.camera_names[v] for v in observed if not self.inliers[i, v]),
            null_views=null_views,
            errors_px=MappingProxyType(dict(zip(names, self.errors_px[i, observed].tolist()))),
            thresholds_px=thresholds,
            num_observed=len(names),
            num_views=self.num_views,
            seed_pair=(self.camera_names[a], self.camera_names[b]),
            refined=True,
            triangulation_angle_deg=float(self.triangulation_angle_deg[i]),
        )


def robust_lift_batch(
    cameras: Rig | Sequence[Camera],
    uv_px: np.ndarray,
    *,
    epsilon_px: float = DEFAULT_EPSILON_PX_AT_640X480,
    min_angle_deg: float = 0.0,
) -> BatchLiftResult:
    """Lift N points at once, each by `robust_lift`'s pairwise consensus and refinement.

    cameras: the V views. uv_px: (N, V, 2) distorted pixels, view axis in the order of `cameras`;
    a null answer is (NaN, NaN). epsilon_px, min_angle_deg: as `robust_lift`.
    Per point the result equals `robust_lift(cameras, {name: uv or None}, ...)` to rounding
    (`BatchLiftResult.lift_result(i)` gives it in that form); it does not depend on the order of
    the views.
    """
    cams = tuple(cameras)
    names = tuple(cam.name for cam in cams)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise GeometryError(f"batched lift: duplicate camera name '{dup[0]}'")
    if not epsilon_px > 0:
        raise GeometryError(f"batched lift: epsilon_px must be positive, got {epsilon_px}")
    if not 0.0 <= min_angle_deg < 180.0:
        raise GeometryError(f"batched lift: min_angle_deg must be in [0, 180), got {min_angle_deg}")
    uv_given = np.asarray(uv_px, dtype=np.float64)
    if uv_given.ndim != 3 or uv_given.shape[1:] != (len(cams), 2):
        raise GeometryError(f"batched lift: uv_px must have shape (N, {len(cams)}, 2), got {uv_given.shape}")
    nan = np.isnan(uv_given)
    partial = nan.any(axis=2) & ~nan.all(axis=2)
    bad = partial | np.isinf(uv_given).any(axis=2)
    if bad.any():
        i, v = (int(k) for k in np.argwhere(bad)[0])
        raise GeometryError(
            f"batched lift: point {i}, camera '{names[v]}': observation must be a finite (u, v) pixel "
            f"or (nan, nan) for a null answer, got {uv_given[i, v].tolist()}"
        )

    # Work in name order (as robust_lift does, so tie-breaks pick the same pair), report in given order.
    order = np.array(sorted(range(len(cams)), key=lambda v: names[v]), dtype=np.int64)
    n_points, n_views = uv_given.shape[0], len(cams)
    views = _stacked_views(tuple(cams[v] for v in order)) if n_views else None
    observed = ~nan[:, order, 0]
    thresholds = (
        views.diagonal_px * (epsilon_px / REFERENCE_DIAGONAL_PX) if views is not None else np.zeros(0)
    )
    uv = np.where(observed[:, :, None], uv_given[:, order], 0.0)
    if views is not None:
        for v in views.distorted:
            rows = observed[:, v]
            if rows.any():
                uv[rows, v] = views.cameras[v].undistort_pixels(uv[rows, v])

    points = np.full((n_points, 3), np.nan)
    status = np.full(n_points, STATUS_TOO_FEW_VIEWS, dtype=np.int8)
    inliers = np.zeros((n_points, n_views), dtype=bool)
    errors = np.full((n_points, n_views), np.nan)
    seeds = np.full((n_points, 2), -1, dtype=np.int64)
    angles = np.zeros(n_points)
    lift_rows = np.flatnonzero(observed.sum(axis=1) >= 2)
    if lift_rows.size:
        ia, ib = _pairs(n_views)
        per_point = ia.size * n_views * (n_views if min_angle_deg > 0.0 else 1)
        block = max(1, _BLOCK_ENTRIES // max(per_point, 1))
        # Failed candidates and rejected steps run through inf and NaN on purpose (masked after).
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for start in range(0, lift_rows.size, block):
                rows = lift_rows[start : start + block]
                out = _lift_block(views, thresholds, uv[rows], observed[rows], ia, ib, min_angle_deg)
                status[rows], points[rows], inliers[rows], errors[rows], seeds[rows], angles[rows] = out

    inverse = np.empty_like(order)
    inverse[order] = np.arange(n_views)
    seeds_given = np.where(seeds >= 0, order[np.maximum(seeds, 0)], -1)
    inl_given = inliers[:, inverse]
    return BatchLiftResult(
        camera_names=names,
        points_world=points,
        status=status,
        observed=observed[:, inverse],
        inliers=inl_given,
        support=inl_given.sum(axis=1).astype(np.int64),
        errors_px=errors[:, inverse],
        thresholds_px=thresholds[inverse].copy(),
        seed_pairs=seeds_given,
        triangulation_angle_deg=angles,
    )


# ------------------------------------------------------------------------------ private
# Inside a block every array keeps the points on its last axis, (V, n), (3, P, n), ...: numpy's
# elementwise loops then run over long contiguous rows; with (n, V) or batched 3x3 products the
# per-row overhead of a 6-long inner loop dominates.


@dataclass(frozen=True, eq=False)
class _Coefficients:
    """Per-view scalars of the stacked views as (V, 1) columns (broadcast against (V, n))."""

    m: tuple[tuple[np.ndarray, ...], ...]  # m[row][col] of P = K [R | t], each (V, 1)
    near: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    skew: np.ndarray
    R: tuple[np.ndarray, ...]  # columns of R_world_cam, each (3, V, 1)
    centres: np.ndarray  # (3, V, 1)
    M_rows: np.ndarray  # (3V, 3): rows of the P's, x rows of every view, then y rows, then z rows
    p4_rows: np.ndarray  # (3V, 1): their last column
    J_rows: np.ndarray  # (3, 3, V, 1): [P row, column, view] for the Jacobian


@lru_cache(maxsize=256)
def _coefficients(views) -> _Coefficients:
    col = lambda a: np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 1)  # noqa: E731
    P, R = views.P, views.R_world_cam
    return _Coefficients(
        m=tuple(tuple(col(P[:, r, c]) for c in range(4)) for r in range(3)),
        near=col(views.near_m), fx=col(views.fx), fy=col(views.fy), cx=col(views.cx), cy=col(views.cy),
        skew=col(views.skew),
        R=tuple(np.ascontiguousarray(R[:, :, c].T)[:, :, None] for c in range(3)),
        centres=np.ascontiguousarray(views.centres.T)[:, :, None],
        M_rows=np.ascontiguousarray(P[:, :, :3].transpose(1, 0, 2).reshape(-1, 3)),
        p4_rows=np.ascontiguousarray(P[:, :, 3].T.reshape(-1, 1)),
        J_rows=np.ascontiguousarray(P[:, :, :3].transpose(1, 2, 0))[..., None],
    )


def _lift_block(views, thresholds, uv, observed, ia, ib, min_angle_deg):
    """Consensus and refinement of n points (each with two or more answers), views in name order.

    uv: (n, V, 2) ideal pixels (zeros where null); observed: (n, V). Returns (status (n,), points
    (n, 3), inliers (n, V), errors (n, V), seed pairs (n, 2), angles (n,)) for the block.
    """
    n, V = observed.shape
    co = _coefficients(views)
    u = np.ascontiguousarray(uv[:, :, 0].T)  # (V, n)
    v = np.ascontiguousarray(uv[:, :, 1].T)
    obs = np.ascontiguousarray(observed.T)
    thr = np.ascontiguousarray(thresholds).reshape(-1, 1)

    # Unit world rays through the answers, (3, V, n): d = R_world_cam K^-1 [u, v, 1].
    yn = (v - co.cy) / co.fy
    xn = (u - co.cx - co.skew * yn) / co.fx
    dirs = co.R[0] * xn + co.R[1] * yn + co.R[2]
    dirs /= np.sqrt(np.add.reduce(dirs * dirs, axis=0))

    # Ray-midpoint candidates of every pair, (3, P, n) (as robust_lift's `_midpoints`).
    ca, cb = co.centres[:, ia], co.centres[:, ib]  # (3, P, 1)
    da, db = dirs[:, ia], dirs[:, ib]  # (3, P, n)
    w0 = ca - cb
    b = np.add.reduce(da * db, axis=0)
    d = np.add.reduce(da * w0, axis=0)
    e = np.add.reduce(db * w0, axis=0)
    denom = 1.0 - b * b
    parallel = denom <= PARALLEL_SIN**2
    safe = np.where(parallel, 1.0, denom)
    s = (b * e - d) / safe
    t = (e - b * d) / safe
    cand = 0.5 * ((ca + s * da) + (cb + t * db))
    valid = ~parallel & (s > 0) & (t > 0) & obs[ia] & obs[ib]  # (P, n)

    err, front = _raw_errors_soa(co, u[:, None, :], v[:, None, :], cand)  # (V, P, n)
    inlier = (err <= thr[:, :, None]) & front & obs[:, None, :]
    support = np.where(valid, np.add.reduce(inlier, axis=0), -1)
    # fmin maps the NaN and inf of views behind to a finite stand-in, which the mask then zeroes.
    inlier_cost = np.add.reduce(np.fmin(err, _FINITE_STAND_IN) * inlier, axis=0)
    if min_angle_deg > 0.0:
        cos_floor = np.cos(np.radians(min_angle_deg))
        wide = valid & (_span_cosines_soa(co.centres, cand, inlier) <= cos_floor)
        rank = np.where(valid, (wide * (V + 1) + support) * 2 + (b <= cos_floor), -1)
    else:
        rank = support
    top = rank == rank.max(axis=0)
    best = np.argmin(np.where(top, inlier_cost, np.inf), axis=0)  # (n,): first pair among ties
    ok = support.max(axis=0) >= 0
    cols = np.arange(n)
    X = cand[:, best, cols]  # (3, n)
    point_inl = inlier[:, best, cols]  # (V, n)
    pair_mask = np.zeros((V, n), dtype=bool)
    pair_mask[ia[best], cols] = True
    pair_mask[ib[best], cols] = True
    use = np.where(point_inl.sum(axis=0) >= 2, point_inl, pair_mask)

    # Refine on the inliers, re-score, repeat while the inlier set changes (as robust_lift).
    point_err = np.full((V, n), np.nan)
    active = ok.copy()
    for _ in range(MAX_REFINE_ROUNDS):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        X[:, idx] = _refine_soa(co, u[:, idx], v[:, idx], use[:, idx], X[:, idx], REFINE_ITERATIONS, REFINE_TOLERANCE_M)
        e_idx = _errors_soa(co, u[:, idx], v[:, idx], X[:, idx])
        inl = (e_idx <= thr) & obs[:, idx]
        point_err[:, idx], point_inl[:, idx] = e_idx, inl
        stop = np.all(inl == use[:, idx], axis=0) | (inl.sum(axis=0) < 2)
        use[:, idx[~stop]] = inl[:, ~stop]
        active[idx[stop]] = False

    X[:, ~ok] = np.nan
    point_inl &= ok
    point_err = np.where(obs & ok, point_err, np.nan)
    seeds = np.where(ok[:, None], np.stack([ia[best], ib[best]], axis=1), -1)
    cosines = _span_cosines_soa(co.centres, np.nan_to_num(X), point_inl)
    angles = np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0)))
    angles = np.where(ok & (point_inl.sum(axis=0) >= 2), angles, 0.0)
    status = np.where(ok, STATUS_OK, STATUS_NO_PAIR_IN_FRONT).astype(np.int8)
    return status, X.T, point_inl.T, point_err.T, seeds, angles


def _project_soa(co: _Coefficients, X: np.ndarray) -> np.ndarray:
    """h = P [X; 1] per view for points X (3, *S): (3, V, *S), [hx, hy, hz] (one matrix product)."""
    h = co.M_rows @ X.reshape(3, -1) + co.p4_rows
    return h.reshape((3, co.p4_rows.shape[0] // 3) + X.shape[1:])


def _errors_soa(co: _Coefficients, u: np.ndarray, v: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(V, *S) pixel errors of points X (3, *S) against pixels u, v broadcastable to (V, *S); inf
    where a point is not beyond a camera's near limit."""
    err, front = _raw_errors_soa(co, u, v, X)
    err[~front] = np.inf
    return err


def _raw_errors_soa(co: _Coefficients, u: np.ndarray, v: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel errors (V, *S) as `_errors_soa`, meaningful only where `front` (V, *S) is True
    (elsewhere any value, NaN included): the scoring masks them itself, which saves two passes of
    `np.where` over its largest arrays."""
    hx, hy, hz = _project_soa(co, X)
    front = hz > co.near.reshape((-1,) + (1,) * (X.ndim - 1))
    du = hx / hz - u
    dv = hy / hz - v
    du *= du
    dv *= dv
    du += dv
    return np.sqrt(du, out=du), front


def _span_cosines_soa(centres: np.ndarray, X: np.ndarray, inliers: np.ndarray) -> np.ndarray:
    """Cosine (*S) of the widest angle at points X (3, *S) between rays from the centres (3, V, 1)
    of the views in `inliers` (V, *S); 1 where fewer than two; NaN where a point sits at a centre."""
    V = inliers.shape[0]
    if V < 2:
        return np.ones(X.shape[1:])
    ia, ib = _pairs(V)
    rays = X[:, None] - centres.reshape((3, V) + (1,) * (X.ndim - 1))  # (3, V, *S)
    rays /= np.sqrt(np.add.reduce(rays * rays, axis=0))
    cosines = np.add.reduce(rays[:, ia] * rays[:, ib], axis=0)  # (pairs, *S)
    return np.where(inliers[ia] & inliers[ib], cosines, 1.0).min(axis=0)


def _normal_terms(co: _Coefficients, u, v, unused, X):
    """The ten sums [H00, H01, H02, H11, H12, H22, g0, g1, g2, cost] (10, k) of the Gauss-Newton
    normal equations (H = J^T J, g = J^T r, cost = r^T r) at k points X (3, k), over the views not
    in `unused` (V, k); a used view the point is behind makes the cost inf (as `refine_point`)."""
    V, k = u.shape
    h = co.M_rows @ X + co.p4_rows  # (3V, k): hx of every view, then hy, then hz
    hx, hy, hz = h[:V], h[V : 2 * V], h[2 * V :]
    pu, pv = hx / hz, hy / hz
    inv = 1.0 / hz
    # rj[0]: residuals (2, V, k); rj[1 + j]: their derivatives by X_j.
    rj = np.empty((4, 2, V, k))
    np.subtract(pu, u, out=rj[0, 0])
    np.subtract(pv, v, out=rj[0, 1])
    rj[0][:, hz <= 0] = np.inf
    m0, m1, m2 = co.J_rows
    np.multiply(m0 - m2 * pu, inv, out=rj[1:, 0])
    np.multiply(m1 - m2 * pv, inv, out=rj[1:, 1])
    rj[:, :, unused] = 0.0
    return np.add.reduce((rj[_TERM_A] * rj[_TERM_B]).reshape(10, -1, k), axis=1)


#: Factor pairs of the ten normal-equation sums, indices into (r, dr/dX, dr/dY, dr/dZ).
_TERM_A = np.array([1, 1, 1, 2, 2, 3, 1, 2, 3, 0])
_TERM_B = np.array([1, 2, 3, 2, 3, 3, 0, 0, 0, 0])
_H_DIAG = np.array([0, 3, 5])


def _refine_soa(co: _Coefficients, u, v, mask, X0, max_iterations, tolerance_m):
    """`refine_point` on k points at once (Levenberg-damped Gauss-Newton with its stopping rules,
    per point), each on the views of its column of `mask` (V, k). X0: (3, k); returns (3, k).

    Only the points still iterating are kept (compacted as they stop); a trial step is evaluated
    for all of them and applied where `refine_point` would apply it. The state of a point is its
    position and the ten normal-equation sums there."""
    out = np.array(X0, dtype=np.float64)
    X = out.copy()
    unused = ~mask
    terms = _normal_terms(co, u, v, unused, X)
    ids = np.arange(X.shape[1])
    live = np.isfinite(terms[9])
    if not live.all():
        ids, X, terms, u, v, unused = ids[live], X[:, live], terms[:, live], u[:, live], v[:, live], unused[:, live]
    lam = np.zeros(ids.size)
    for _ in range(max_iterations):
        if ids.size == 0:
            break
        H = terms[:6].copy()
        H[_H_DIAG] += lam * H[_H_DIAG]  # H + lam diag(H); exactly H where lam is 0
        step, solvable = _solve3_soa(H, -terms[6:9])
        cost = terms[9]
        step_norm = np.sqrt(np.add.reduce(step * step, axis=0))
        small = solvable & (step_norm <= tolerance_m * np.maximum(1.0, np.sqrt(np.add.reduce(X * X, axis=0))))
        trying = solvable & ~small
        X_new = X + step
        terms_new = _normal_terms(co, u, v, unused, X_new)
        cost_new = terms_new[9]
        finite = np.isfinite(cost_new)
        better = trying & finite & (cost_new <= cost)
        rejected = trying & ~better
        # A rejected step: at the minimum to rounding (stop), or more damping (stop beyond 1e8).
        at_min = rejected & finite & (cost_new - cost <= RELATIVE_COST_TOLERANCE * cost)
        more = rejected & ~at_min
        lam = np.where(more | ~solvable, np.maximum(10.0 * lam, 1e-6), lam)
        lam_acc = 0.1 * lam
        lam = np.where(better, np.where(lam_acc < 1e-9, 0.0, lam_acc), lam)
        converged = better & ((cost - cost_new <= RELATIVE_COST_TOLERANCE * cost_new) | (cost_new == 0.0))
        X = np.where(better, X_new, X)
        terms = np.where(better, terms_new, terms)
        finished = small | at_min | (more & (lam > 1e8)) | converged
        if finished.any():
            out[:, ids[finished]] = X[:, finished]
            keep = ~finished
            ids, X, terms, lam = ids[keep], X[:, keep], terms[:, keep], lam[keep]
            u, v, unused = u[:, keep], v[:, keep], unused[:, keep]
    out[:, ids] = X
    return out


def _solve3_soa(H: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solutions (3, k) of k symmetric 3x3 systems A x = rhs (3, k) by Cramer's rule, as
    `triangulation._solve3` (the same products; the adjugate of a symmetric matrix is symmetric),
    and (k,) flags: False where A is (nearly) singular. H: (6, k) upper triangle
    [a00, a01, a02, a11, a12, a22]."""
    a, b, c, e, f, i = H
    co0, co1, co2 = e * i - f * f, f * c - b * i, b * f - e * c
    q11, q12, q22 = a * i - c * c, c * b - a * f, a * e - b * b
    det = a * co0 + b * co1 + c * co2
    scale = np.maximum.reduce(np.abs(H), axis=0)
    solvable = np.isfinite(det) & ~(np.abs(det) <= 1e-14 * scale**3)
    r0, r1, r2 = rhs
    x = np.empty_like(rhs)
    np.add(co0 * r0 + co1 * r1, co2 * r2, out=x[0])
    np.add(co1 * r0 + q11 * r1, q12 * r2, out=x[1])
    np.add(co2 * r0 + q12 * r1, q22 * r2, out=x[2])
    x /= np.where(solvable, det, 1.0)
    return x, solvable
