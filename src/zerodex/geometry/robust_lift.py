"""The paper's robust lift: one 3D point from per-view 2D answers, some of them wrong or missing,
by pairwise triangulation and reprojection consensus over all views.

For every pair of observed views a candidate is triangulated (closed-form ray midpoint), scored
by how many views reproject within epsilon, the best-supported candidate is kept (ties: lower
summed inlier error), refined by Gauss-Newton on its inliers, and re-scored until its inlier set
stops changing. The caller accepts it or not with `accepted(result, tau_frac, min_angle_deg)`.

With a triangulation-angle floor (`min_angle_deg > 0`) the angle is part of the scoring, not a
test applied to the winner afterwards. Candidates are ranked by, in order:
1. angle-qualified: the rays of the candidate's supporting views span at least `min_angle_deg`
   at the candidate (a qualified candidate beats any unqualified one, whatever their support:
   an unqualified one could not be accepted under the same floor);
2. support (number of views within their threshold);
3. the seed pair's own rays span at least `min_angle_deg` (among equal support, a hypothesis
   seeded by two near-parallel rays, whose depth is barely constrained, yields to a wide seed);
4. lower summed inlier error.
Why: two near-parallel rays meet within any pixel threshold at some depth, so a narrow pair
agreeing is weak evidence, while a wide pair must also satisfy the epipolar constraint. On a
3-view rig with a stereo pair every pair may reach support 2, and the error tie-break alone
prefers the stereo pair (its rays nearly intersect) although its depth is the worst known.
With `min_angle_deg = 0` every candidate qualifies on 1 and 3, and the ranking is the paper's
(support, then error), exactly as without the floor. When no candidate qualifies, the
best-supported one is still returned (its `triangulation_angle_deg` tells the caller why it
fails `accepted`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType

import numpy as np

from zerodex.geometry.camera import REFERENCE_DIAGONAL_PX, Camera
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.rig import Rig
from zerodex.geometry.triangulation import refine_point

#: The paper's consensus threshold, stated for a 640x480 image and scaled with each image's diagonal.
DEFAULT_EPSILON_PX_AT_640X480 = 20.0
#: Fraction of the rig's views that must support a point for it to be accepted (tau = 0.5 M).
DEFAULT_TAU_FRAC = 0.5
#: Rounds of refinement on the inliers and re-scoring after the consensus step.
MAX_REFINE_ROUNDS = 3
#: Gauss-Newton in the lift stops at steps below this (0.1 micrometre: far below any pixel's worth).
REFINE_TOLERANCE_M = 1e-7
#: Rays whose directions' cross product is below this (sin of the angle) are treated as parallel.
PARALLEL_SIN = 1e-9


@dataclass(frozen=True)
class LiftResult:
    """Outcome of `robust_lift` for one semantic point.

    point_world: (3,) float64 metres, world frame; None when fewer than two views answered or no
        pair of answers triangulates in front of its cameras (see `reason`).
    support: number of views whose reprojection error is at most their threshold.
    support_views / outlier_views: observed views within / beyond their threshold (names, sorted).
    null_views: views of the rig without an answer (sorted).
    errors_px: observed view name -> reprojection error of `point_world` in pixels of the ideal
        (undistorted) image; inf where the point is behind that camera.
    thresholds_px: observed view name -> epsilon scaled to that camera's image diagonal.
    num_observed: views that answered; num_views: M, views of the rig.
    seed_pair: the two views whose candidate won the consensus.
    refined: Gauss-Newton ran (on the inliers, or on the seed pair when fewer than two agree);
        support and errors are those of the refined point.
    triangulation_angle_deg: the widest angle between two supporting views' rays at the point
        (0 with fewer than two): a small angle means a narrow baseline and a poorly known depth,
        however well the views agree.
    """

    point_world: np.ndarray | None
    support: int
    support_views: tuple[str, ...]
    outlier_views: tuple[str, ...]
    null_views: tuple[str, ...]
    errors_px: Mapping[str, float]
    thresholds_px: Mapping[str, float]
    num_observed: int
    num_views: int
    seed_pair: tuple[str, str] | None
    refined: bool
    reason: str = ""
    triangulation_angle_deg: float = 0.0

    @property
    def ok(self) -> bool:
        """A point was produced (whether it is accepted is the caller's call: `accepted`)."""
        return self.point_world is not None

    def is_accepted(self, tau_frac: float = DEFAULT_TAU_FRAC, min_angle_deg: float = 0.0) -> bool:
        return accepted(self, tau_frac, min_angle_deg)


def accepted(result: LiftResult, tau_frac: float = DEFAULT_TAU_FRAC, min_angle_deg: float = 0.0) -> bool:
    """True when the lift produced a point supported by at least `tau_frac * M` views whose rays
    span at least `min_angle_deg` at the point (0: the paper's rule, support alone)."""
    if not 0.0 <= tau_frac <= 1.0:
        raise GeometryError(f"tau_frac must be in [0, 1], got {tau_frac}")
    if not 0.0 <= min_angle_deg < 180.0:
        raise GeometryError(f"min_angle_deg must be in [0, 180), got {min_angle_deg}")
    return result.ok and result.support >= tau_frac * result.num_views and result.triangulation_angle_deg >= min_angle_deg


def robust_lift(
    cameras: Rig | Sequence[Camera],
    observations_px: Mapping[str, object],
    *,
    epsilon_px: float = DEFAULT_EPSILON_PX_AT_640X480,
    min_angle_deg: float = 0.0,
) -> LiftResult:
    """Lift per-view answers to one world point by pairwise triangulation and reprojection consensus.

    cameras: the rig (M views). observations_px: camera name -> (u, v) distorted pixel, or None
    for a null answer; views missing from the mapping count as null. epsilon_px: the consensus
    threshold at 640x480, scaled per view by `Camera.scaled_threshold_px`. min_angle_deg: the
    triangulation-angle floor applied while ranking the pair candidates (module docstring); pass
    the same value to `accepted`. 0 ranks by support and error alone.
    The result does not depend on the order of the views (they are processed sorted by name).
    """
    cams = tuple(cameras)
    by_name: dict[str, Camera] = {}
    for cam in cams:
        if cam.name in by_name:
            raise GeometryError(f"robust lift: duplicate camera name '{cam.name}'")
        by_name[cam.name] = cam
    if not epsilon_px > 0:
        raise GeometryError(f"robust lift: epsilon_px must be positive, got {epsilon_px}")
    if not 0.0 <= min_angle_deg < 180.0:
        raise GeometryError(f"robust lift: min_angle_deg must be in [0, 180), got {min_angle_deg}")
    unknown = sorted(set(observations_px) - set(by_name))
    if unknown:
        raise GeometryError(f"robust lift: no camera named {', '.join(map(repr, unknown))} (cameras: {', '.join(by_name)})")

    names = sorted(n for n, obs in observations_px.items() if obs is not None)
    null_views = tuple(sorted(n for n in by_name if n not in names))
    uv_list = []
    for name in names:
        uv = np.asarray(observations_px[name], dtype=np.float64).reshape(-1)
        if uv.shape != (2,) or not np.all(np.isfinite(uv)):
            raise GeometryError(f"robust lift: camera '{name}': observation must be a finite (u, v) pixel, got {observations_px[name]!r}")
        uv_list.append(uv)
    n = len(names)
    empty = MappingProxyType({})
    if n < 2:
        thresholds = np.array([by_name[name].scaled_threshold_px(epsilon_px) for name in names])
        return LiftResult(
            None, 0, (), tuple(names), null_views, empty, MappingProxyType(dict(zip(names, thresholds.tolist()))),
            n, len(cams), None, False, reason=f"{n} view(s) answered; at least two are needed",
        )

    views = _stacked_views(tuple(by_name[name] for name in names))
    thresholds = views.diagonal_px * (epsilon_px / REFERENCE_DIAGONAL_PX)
    uv = np.stack(uv_list)
    for i in views.distorted:
        uv[i] = views.cameras[i].undistort_pixels(uv[i])[0]
    P, near = views.P, views.near_m

    # World ray directions through the observations: d = R_world_cam K^-1 [u, v, 1].
    y = (uv[:, 1] - views.cy) / views.fy
    x = (uv[:, 0] - views.cx - views.skew * y) / views.fx
    dirs = views.R_world_cam[:, :, 0] * x[:, None] + views.R_world_cam[:, :, 1] * y[:, None] + views.R_world_cam[:, :, 2]
    dirs /= np.sqrt(np.sum(dirs * dirs, axis=1, keepdims=True))
    centres = views.centres

    ia, ib = _pairs(n)
    candidates, valid = _midpoints(centres[ia], dirs[ia], centres[ib], dirs[ib])
    errors = _errors(P, uv, near, candidates)  # (pairs, views)
    inlier = errors <= thresholds
    support = np.where(valid, inlier.sum(axis=1), -1)
    if support.max() < 0:
        return LiftResult(
            None, 0, (), tuple(names), null_views, empty, MappingProxyType(dict(zip(names, thresholds.tolist()))),
            n, len(cams), None, False, reason="no pair of answers triangulates in front of both cameras",
        )
    inlier_cost = np.where(inlier, errors, 0.0).sum(axis=1)
    if min_angle_deg > 0.0:
        wide = valid & (_span_cosines(centres, candidates, inlier) <= np.cos(np.radians(min_angle_deg)))
        wide_seed = np.einsum("pi,pi->p", dirs[ia], dirs[ib]) <= np.cos(np.radians(min_angle_deg))
        # Lexicographic (qualified, support, wide seed): one integer key, larger is better.
        rank = np.where(valid, (wide * (n + 1) + support) * 2 + wide_seed, -1)
    else:
        rank = support
    top = np.flatnonzero(rank == rank.max())
    best = int(top[np.argmin(inlier_cost[top])])
    point = candidates[best]
    point_inliers = inlier[best]

    # Refine on the inliers (on the seed pair while fewer than two), re-score, and repeat until
    # the inlier set stops changing: the reported support is that of the reported point.
    use = point_inliers if point_inliers.sum() >= 2 else _pair_mask(n, ia[best], ib[best])
    for _ in range(MAX_REFINE_ROUNDS):
        point, _, _ = refine_point(P[use], uv[use], point, max_iterations=10, tolerance_m=REFINE_TOLERANCE_M)
        point_errors = _errors(P, uv, near, point[None, :])[0]
        point_inliers = point_errors <= thresholds
        if np.array_equal(point_inliers, use) or point_inliers.sum() < 2:
            break
        use = point_inliers

    return LiftResult(
        point_world=point,
        support=int(point_inliers.sum()),
        support_views=tuple(nm for nm, ok in zip(names, point_inliers) if ok),
        outlier_views=tuple(nm for nm, ok in zip(names, point_inliers) if not ok),
        null_views=null_views,
        errors_px=MappingProxyType(dict(zip(names, point_errors.tolist()))),
        thresholds_px=MappingProxyType(dict(zip(names, thresholds.tolist()))),
        num_observed=n,
        num_views=len(cams),
        seed_pair=(names[ia[best]], names[ib[best]]),
        refined=True,
        triangulation_angle_deg=_widest_angle_deg(centres[point_inliers], point),
    )


def _widest_angle_deg(centres: np.ndarray, point: np.ndarray) -> float:
    """Widest angle (degrees) at `point` between rays from the (K, 3) camera centres."""
    if centres.shape[0] < 2:
        return 0.0
    rays = point[None, :] - centres
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    cosines = np.clip(rays @ rays.T, -1.0, 1.0)
    return float(np.degrees(np.arccos(cosines.min())))


def _span_cosines(centres: np.ndarray, points: np.ndarray, inlier: np.ndarray) -> np.ndarray:
    """(C,) cosine of the widest angle at each of C points between the rays from the (V, 3) camera
    centres of its inlier views ((C, V) bool); 1 (angle 0) where fewer than two views are inliers."""
    rays = points[:, None, :] - centres[None, :, :]  # (C, V, 3)
    with np.errstate(invalid="ignore", divide="ignore"):  # a point at a centre: NaN, never qualifies
        rays /= np.linalg.norm(rays, axis=2, keepdims=True)
    cosines = np.einsum("cvi,cwi->cvw", rays, rays)
    both = inlier[:, :, None] & inlier[:, None, :]
    return np.where(both, cosines, 1.0).min(axis=(1, 2))


@dataclass(frozen=True, eq=False)
class _Views:
    """Arrays of a tuple of cameras, stacked once and reused (cameras are immutable)."""

    cameras: tuple[Camera, ...]
    P: np.ndarray  # (V, 3, 4) K [R | t]
    R_world_cam: np.ndarray  # (V, 3, 3)
    centres: np.ndarray  # (V, 3)
    fx: np.ndarray
    fy: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    skew: np.ndarray
    near_m: np.ndarray
    diagonal_px: np.ndarray
    distorted: tuple[int, ...]


@lru_cache(maxsize=256)
def _stacked_views(cameras: tuple[Camera, ...]) -> _Views:
    K = np.stack([cam.K for cam in cameras])
    return _Views(
        cameras=cameras,
        P=np.stack([cam.projection_matrix for cam in cameras]),
        R_world_cam=np.stack([cam.T_world_cam[:3, :3] for cam in cameras]),
        centres=np.stack([cam.T_world_cam[:3, 3] for cam in cameras]),
        fx=K[:, 0, 0].copy(),
        fy=K[:, 1, 1].copy(),
        cx=K[:, 0, 2].copy(),
        cy=K[:, 1, 2].copy(),
        skew=K[:, 0, 1].copy(),
        near_m=np.array([cam.near_m for cam in cameras]),
        diagonal_px=np.array([cam.diagonal_px for cam in cameras]),
        distorted=tuple(i for i, cam in enumerate(cameras) if cam.has_distortion),
    )


def _midpoints(
    c_a: np.ndarray, d_a: np.ndarray, c_b: np.ndarray, d_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints (P, 3) of the closest points of P ray pairs, and (P,) validity (not parallel, both in front)."""
    w0 = c_a - c_b
    b = np.einsum("pi,pi->p", d_a, d_b)
    d = np.einsum("pi,pi->p", d_a, w0)
    e = np.einsum("pi,pi->p", d_b, w0)
    denom = 1.0 - b * b  # unit directions: a = c = 1
    parallel = denom <= PARALLEL_SIN**2
    safe = np.where(parallel, 1.0, denom)
    s = (b * e - d) / safe
    t = (e - b * d) / safe
    points = 0.5 * ((c_a + s[:, None] * d_a) + (c_b + t[:, None] * d_b))
    valid = ~parallel & (s > 0) & (t > 0)
    return points, valid


def _errors(P: np.ndarray, uv: np.ndarray, near_m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(C, V) pixel errors of C points in V views; inf where a point is not beyond a camera's near limit."""
    h = points @ P[:, :, :3].reshape(-1, 3).T  # (C, 3V): row-major (view, coordinate)
    h = h.reshape(points.shape[0], -1, 3) + P[:, :, 3]
    depth = h[..., 2]
    front = depth > near_m
    safe = np.where(front, depth, 1.0)
    du = h[..., 0] / safe - uv[:, 0]
    dv = h[..., 1] / safe - uv[:, 1]
    return np.where(front, np.sqrt(du * du + dv * dv), np.inf)


@lru_cache(maxsize=64)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (a, b), a < b, of all pairs of n views."""
    ia, ib = np.triu_indices(n, k=1)
    ia.setflags(write=False)
    ib.setflags(write=False)
    return ia, ib


def _pair_mask(n: int, a: int, b: int) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    mask[[a, b]] = True
    return mask
