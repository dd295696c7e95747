"""Ray candidates for reference-view ray voting: points at a grid of depths along the ray of a
reference pixel, and where each lands in every other view (with in-front and in-image flags).

Depth means the z coordinate in the reference camera's frame (what a depth image stores), not the
distance along the ray; the two agree only at the principal point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.rig import Rig

DEFAULT_MIN_DEPTH_M = 0.5
DEFAULT_MAX_DEPTH_M = 2.0
DEFAULT_STEP_M = 0.05


@dataclass(frozen=True)
class RayCandidates:
    """Depth candidates along one reference pixel's ray and their projections into the other views.

    reference: name of the reference camera; uv_px: (2,) the reference pixel (distorted, as given).
    depths_m: (K,) camera-frame z of each candidate in the reference camera.
    points_world: (K, 3) the candidates in the world frame, metres.
    views: names of the other views, in rig order.
    uv_px_per_view: (V, K, 2) distorted pixels of each candidate in each view (NaN where behind).
    in_front: (V, K) bool, candidate in front of that view's camera.
    in_image: (V, K) bool, in front and inside that view's image.
    """

    reference: str
    uv_px: np.ndarray
    depths_m: np.ndarray
    points_world: np.ndarray
    views: tuple[str, ...]
    uv_px_per_view: np.ndarray
    in_front: np.ndarray
    in_image: np.ndarray

    @property
    def num_candidates(self) -> int:
        return int(self.depths_m.shape[0])

    def view_index(self, name: str) -> int:
        try:
            return self.views.index(name)
        except ValueError:
            raise GeometryError(
                f"ray candidates: no view named '{name}' (views: {', '.join(self.views) or 'none'})"
            ) from None

    def visible_in(self, name: str) -> np.ndarray:
        """(K,) indices of the candidates visible (in front and inside the image) in view `name`."""
        return np.flatnonzero(self.in_image[self.view_index(name)])


def depth_grid(
    min_depth_m: float = DEFAULT_MIN_DEPTH_M, max_depth_m: float = DEFAULT_MAX_DEPTH_M, step_m: float = DEFAULT_STEP_M
) -> np.ndarray:
    """(K,) depths from `min_depth_m` to `max_depth_m` inclusive in steps of `step_m` (0.5..2.0 by 0.05: 31)."""
    if not (np.isfinite(min_depth_m) and np.isfinite(max_depth_m) and np.isfinite(step_m)):
        raise GeometryError(f"depth grid must be finite, got {min_depth_m}..{max_depth_m} step {step_m}")
    if min_depth_m <= 0 or max_depth_m < min_depth_m or step_m <= 0:
        raise GeometryError(
            f"depth grid needs 0 < min <= max and step > 0, got {min_depth_m}..{max_depth_m} m step {step_m} m"
        )
    count = int(np.floor((max_depth_m - min_depth_m) / step_m + 1e-9)) + 1
    return np.round(min_depth_m + step_m * np.arange(count, dtype=np.float64), 12)


def ray_candidates(
    cameras: Rig | Sequence[Camera],
    reference: str,
    uv_px: np.ndarray,
    *,
    depths_m: np.ndarray | None = None,
    min_depth_m: float = DEFAULT_MIN_DEPTH_M,
    max_depth_m: float = DEFAULT_MAX_DEPTH_M,
    step_m: float = DEFAULT_STEP_M,
) -> RayCandidates:
    """Candidates at camera-frame depths along the ray of (2,) pixel `uv_px` of camera `reference`.

    `depths_m` (K,) overrides the grid `min_depth_m..max_depth_m` by `step_m` (inclusive).
    Every other camera of `cameras` gets the candidates' pixels and visibility flags.
    """
    cams = tuple(cameras)
    matches = [cam for cam in cams if cam.name == reference]
    if not matches:
        raise GeometryError(f"ray candidates: no reference camera '{reference}' (cameras: {', '.join(c.name for c in cams)})")
    ref = matches[0]
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1)
    if uv.shape != (2,) or not np.all(np.isfinite(uv)):
        raise GeometryError(f"ray candidates: camera '{reference}': pixel must be a finite (u, v), got {uv_px!r}")
    if depths_m is None:
        depths = depth_grid(min_depth_m, max_depth_m, step_m)
    else:
        depths = np.asarray(depths_m, dtype=np.float64).reshape(-1)
        if depths.size == 0 or not np.all(np.isfinite(depths)) or np.any(depths <= 0):
            raise GeometryError(f"ray candidates: depths must be finite and positive, got {depths.tolist()}")
    points = ref.pixels_at_depth_to_world(np.repeat(uv[None, :], depths.size, axis=0), depths)
    others = tuple(cam for cam in cams if cam.name != reference)
    if others:
        projections = [cam.project(points) for cam in others]
        uv_views = np.stack([p.uv_px for p in projections])
        in_front = np.stack([p.in_front for p in projections])
        in_image = np.stack([p.in_image for p in projections])
    else:
        uv_views = np.zeros((0, depths.size, 2))
        in_front = np.zeros((0, depths.size), dtype=bool)
        in_image = np.zeros((0, depths.size), dtype=bool)
    return RayCandidates(
        reference=reference,
        uv_px=uv,
        depths_m=depths,
        points_world=points,
        views=tuple(cam.name for cam in others),
        uv_px_per_view=uv_views,
        in_front=in_front,
        in_image=in_image,
    )
