"""The paper's robust lift: one 3D point from per-view 2D answers, some of them wrong or missing,
by pairwise triangulation and reprojection consensus over all views.

For every pair of observed views a candidate is triangulated (closed-form ray midpoint), scored
by how many views reproject within epsilon, the best-supported candidate is kept (ties: lower
summed inlier error), refined by Gauss-Newton on its inliers, and re-scored until its inlier set
stops changing. The caller accepts it or not with `accepted(result, tau_frac)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.rig import Rig
from zerodex.geometry.triangulation import refine_point

#: The paper's consensus threshold, stated for a 640x480 image and scaled with each image's diagonal.
DEFAULT_EPSILON_PX_AT_640X480 = 20.0
#: Fraction of the rig's views that must support a point for it to be accepted (tau = 0.5 M).
DEFAULT_TAU_FRAC = 0.5
#: Rounds of refinement on the inliers and re-scoring after the consensus step.
MAX_REFINE_ROUNDS = 3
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

    @property
    def ok(self) -> bool:
        """A point was produced (whether it is accepted is the caller's call: `accepted`)."""
        return self.point_world is not None

    def is_accepted(self, tau_frac: float = DEFAULT_TAU_FRAC) -> bool:
        return accepted(self, tau_frac)


def accepted(result: LiftResult, tau_frac: float = DEFAULT_TAU_FRAC) -> bool:
    """True when the lift produced a point supported by at least `tau_frac * M` views."""
    if not 0.0 <= tau_frac <= 1.0:
        raise GeometryError(f"tau_frac must be in [0, 1], got {tau_frac}")
    return result.ok and result.support >= tau_frac * result.num_views


def robust_lift(
    cameras: Rig | Sequence[Camera],
    observations_px: Mapping[str, object],
    *,
    epsilon_px: float = DEFAULT_EPSILON_PX_AT_640X480,
) -> LiftResult:
    """Lift per-view answers to one world point by pairwise triangulation and reprojection consensus.

    cameras: the rig (M views). observations_px: camera name -> (u, v) distorted pixel, or None
    for a null answer; views missing from the mapping count as null. epsilon_px: the consensus
    threshold at 640x480, scaled per view by `Camera.scaled_threshold_px`.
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
    view_cams = [by_name[name] for name in names]
    thresholds = np.array([cam.scaled_threshold_px(epsilon_px) for cam in view_cams])
    empty = MappingProxyType({})
    if n < 2:
        return LiftResult(
            None, 0, (), tuple(names), null_views, empty, MappingProxyType(dict(zip(names, thresholds.tolist()))),
            n, len(cams), None, False, reason=f"{n} view(s) answered; at least two are needed",
        )

    uv = np.stack(uv_list)
    for i, cam in enumerate(view_cams):
        if cam.has_distortion:
            uv[i] = cam.undistort_pixels(uv[i])[0]
    P = np.stack([cam.projection_matrix for cam in view_cams])
    K = np.stack([cam.K for cam in view_cams])
    R_world_cam = np.stack([cam.T_world_cam[:3, :3] for cam in view_cams])
    centres = np.stack([cam.T_world_cam[:3, 3] for cam in view_cams])
    near = np.array([cam.near_m for cam in view_cams])

    # World ray directions through the observations: d = R_world_cam K^-1 [u, v, 1].
    y = (uv[:, 1] - K[:, 1, 2]) / K[:, 1, 1]
    x = (uv[:, 0] - K[:, 0, 2] - K[:, 0, 1] * y) / K[:, 0, 0]
    dirs_cam = np.stack([x, y, np.ones(n)], axis=1)
    dirs = np.einsum("vij,vj->vi", R_world_cam, dirs_cam)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)

    ia, ib = np.triu_indices(n, k=1)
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
    top = np.flatnonzero(support == support.max())
    best = int(top[np.argmin(inlier_cost[top])])
    point = candidates[best]
    point_errors = errors[best]
    point_inliers = inlier[best]
    best_support = int(support[best])

    # Refine on the inliers (on the seed pair while fewer than two), re-score, and repeat until
    # the inlier set stops changing: the reported support is that of the reported point.
    use = point_inliers if point_inliers.sum() >= 2 else _pair_mask(n, ia[best], ib[best])
    for _ in range(MAX_REFINE_ROUNDS):
        point, _, _ = refine_point(P[use], uv[use], point, max_iterations=10, tolerance_m=1e-9)
        point_errors = _errors(P, uv, near, point[None, :])[0]
        point_inliers = point_errors <= thresholds
        if np.array_equal(point_inliers, use) or point_inliers.sum() < 2:
            break
        use = point_inliers
    best_support = int(point_inliers.sum())

    return LiftResult(
        point_world=point,
        support=best_support,
        support_views=tuple(nm for nm, ok in zip(names, point_inliers) if ok),
        outlier_views=tuple(nm for nm, ok in zip(names, point_inliers) if not ok),
        null_views=null_views,
        errors_px=MappingProxyType(dict(zip(names, point_errors.tolist()))),
        thresholds_px=MappingProxyType(dict(zip(names, thresholds.tolist()))),
        num_observed=n,
        num_views=len(cams),
        seed_pair=(names[ia[best]], names[ib[best]]),
        refined=True,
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
    h = np.einsum("vij,cj->cvi", P[:, :, :3], points) + P[:, :, 3]
    depth = h[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.sqrt(np.sum((h[..., :2] / depth[..., None] - uv) ** 2, axis=-1))
    return np.where(depth > near_m, err, np.inf)


def _pair_mask(n: int, a: int, b: int) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    mask[[a, b]] = True
    return mask
