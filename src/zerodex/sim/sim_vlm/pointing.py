"""The simulated VLM's geometric answers: points, boxes and ray votes in one view, with noise.

Pure functions over a view's label map and `Camera`; every random draw comes from the Generator
passed in, always in the same order, so a query's answer depends only on its own stream.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.sim.sim_vlm.profile import NoiseProfile
from zerodex.sim.sim_vlm.truth import UNLABELLED, LabelledView, SurfaceTruth

PointReason = Literal["visible", "surface_at_centre", "occluded_null", "out_of_frame"]


@dataclass(frozen=True)
class PointOutcome:
    """A point answer in one view and why it is what it is.

    uv_px: (2,) float64 pixel (column, row) after noise and clipping, or None for a null answer.
    aimed_uv_px: (2,) the noiseless pixel aimed at, or None. reason: which branch of the model gave it.
    surface_label: the label seen at the aimed pixel (the part itself, an occluder, or 0), or None.
    """

    uv_px: np.ndarray | None
    aimed_uv_px: np.ndarray | None
    reason: PointReason
    surface_label: int | None

    def yx_1000(self, camera: Camera) -> tuple[float, float] | None:
        """The answer as VLM [y, x] in 0..1000, or None."""
        if self.uv_px is None:
            return None
        y, x = camera.pixels_to_yx_1000(self.uv_px[None, :])[0]
        return (float(y), float(x))


def visible_centre_px(mask: np.ndarray) -> np.ndarray | None:
    """(2,) pixel (u, v) at the centre of a mask's visible portion, or None for an empty mask.

    The centre is the mask's centroid when the pixel containing the centroid belongs to the mask
    (convex-ish shapes); otherwise (rings, L shapes, a part split by an occluder) it is the mask
    pixel nearest the centroid, so the point always lands on the visible surface.
    """
    vs, us = np.nonzero(mask)
    if us.size == 0:
        return None
    centroid = np.array([us.mean(), vs.mean()])
    u_c, v_c = int(np.rint(centroid[0])), int(np.rint(centroid[1]))
    if mask[v_c, u_c]:
        return centroid
    d2 = (us - centroid[0]) ** 2 + (vs - centroid[1]) ** 2
    i = int(np.argmin(d2))
    return np.array([float(us[i]), float(vs[i])])


def point_in_view(
    view: LabelledView, surface: SurfaceTruth, profile: NoiseProfile, rng: np.random.Generator
) -> PointOutcome:
    """Where the simulated VLM points for `surface` in `view` (the issue's occlusion rule, plus noise).

    Surfaces (aim "visible_centre"; "centroid" for groups, the unsnapped centroid of the visible pixels,
    or with `members` the mean of the visible instances' centroids):
    - visible fraction >= threshold and visible pixels exist: aim at the visible centre;
    - otherwise, if the surface's projected centre is in the image: with probability
      `occluder_probability` aim at that pixel (whatever surface is seen there, usually the
      occluder), else null;
    - otherwise (projected centre out of frame or behind the camera): null.
    Regions (aim "region": a cavity or a top is a place, not a surface): aim at the projected
    centre when the pixel there shows the owning object itself (its rim, walls, floor); when
    another object is seen there, the occlusion rule above applies; out of frame: null.
    The aimed pixel gets isotropic Gaussian noise (sigma scaled with the image diagonal) and is
    clipped to the image. Draws: one uniform, then two normals, always.
    """
    camera = view.camera
    u_occluder = rng.random()
    noise = rng.standard_normal(2) * profile.point_sigma_px(camera.width, camera.height)
    aimed: np.ndarray | None = None
    reason: PointReason
    centre_px = _projected_centre_px(view, surface)
    if surface.aim == "region":
        visible = centre_px is not None and view.label_at(centre_px) in surface.owner_labels
        aimed = centre_px if visible else None
    elif surface.fraction_in(view.name) >= profile.occlusion.visible_fraction_threshold:
        if surface.aim == "visible_centre":
            aimed = view.visible_centre(surface.labels)
        elif surface.members:
            aimed = view.members_centroid(surface.members)
        else:
            aimed = view.visible_centroid(surface.labels)
    if aimed is not None:
        reason = "visible"
    elif centre_px is None:
        reason = "out_of_frame"
    elif u_occluder < profile.occlusion.occluder_probability:
        aimed = centre_px
        reason = "surface_at_centre"
    else:
        reason = "occluded_null"
    if aimed is None:
        return PointOutcome(None, None, reason, None)
    label = view.label_at(aimed)
    uv = clip_to_image(aimed + noise, camera)
    return PointOutcome(uv, aimed, reason, label)


def _projected_centre_px(view: LabelledView, surface: SurfaceTruth) -> np.ndarray | None:
    """(2,) the pixel (integer u, v) containing the surface's projected centre, or None out of frame."""
    camera = view.camera
    proj = camera.project(surface.centre_world[None, :])
    if not bool(proj.in_image[0]):
        return None
    return np.clip(np.rint(proj.uv_px[0]), [0, 0], [camera.width - 1, camera.height - 1])


def clip_to_image(uv_px: np.ndarray, camera: Camera) -> np.ndarray:
    """(2,) or (N, 2) pixels clipped to the image area (-0.5..W-0.5, -0.5..H-0.5)."""
    lo = np.array([-0.5, -0.5])
    hi = np.array([camera.width - 0.5, camera.height - 0.5])
    return np.clip(np.asarray(uv_px, dtype=np.float64), lo, hi)


def mask_box_px(mask: np.ndarray) -> np.ndarray | None:
    """(4,) pixel box (u_min, v_min, u_max, v_max) enclosing the mask's pixels (pixel edges), or None."""
    vs, us = np.nonzero(mask)
    if us.size == 0:
        return None
    return np.array([us.min() - 0.5, vs.min() - 0.5, us.max() + 0.5, vs.max() + 0.5], dtype=np.float64)


def noisy_box_yx_1000(
    box_px: np.ndarray, camera: Camera, profile: NoiseProfile, rng: np.random.Generator
) -> tuple[float, float, float, float]:
    """A pixel box (u_min, v_min, u_max, v_max) with edge noise -> VLM box [y1, x1, y2, x2] in 0..1000.

    Each edge moves by Gaussian noise with std `edge_sigma_fraction` times the box's extent along
    that edge's axis; edges are then reordered if they crossed and clipped to the image.
    Draws: four normals, always.
    """
    u0, v0, u1, v1 = (float(b) for b in box_px)
    frac = profile.box.edge_sigma_fraction
    n = rng.standard_normal(4)
    u0n, u1n = u0 + n[0] * frac * (u1 - u0), u1 + n[2] * frac * (u1 - u0)
    v0n, v1n = v0 + n[1] * frac * (v1 - v0), v1 + n[3] * frac * (v1 - v0)
    lo = clip_to_image(np.array([min(u0n, u1n), min(v0n, v1n)]), camera)
    hi = clip_to_image(np.array([max(u0n, u1n), max(v0n, v1n)]), camera)
    (y1, x1), (y2, x2) = camera.pixels_to_yx_1000(np.stack([lo, hi]))
    return (float(y1), float(x1), float(y2), float(x2))


def box_in_view(
    view: LabelledView,
    point: PointOutcome,
    surface: SurfaceTruth,
    surface_of_label: Mapping[int, tuple[int, ...]],
    profile: NoiseProfile,
    rng: np.random.Generator,
) -> tuple[float, float, float, float] | None:
    """The box the simulated VLM draws for `surface`, consistent with its point answer `point`.

    A visible surface gets the box of its visible mask; a surface the model mistook for the
    occluder gets the box of the occluder's visible mask (`surface_of_label` maps a label to all
    labels of the surface it belongs to); a null point, or a point on unlabelled pixels, gives None.
    """
    if point.uv_px is None:
        return None
    if point.reason == "visible":
        labels = surface.labels
    else:
        if point.surface_label in (None, UNLABELLED) or point.surface_label not in surface_of_label:
            return None
        labels = surface_of_label[point.surface_label]
    box = mask_box_px(view.mask(labels))
    if box is None:
        return None
    return noisy_box_yx_1000(box, view.camera, profile, rng)


def ray_votes(
    aimed_uv_px: np.ndarray | None,
    candidates_uv_px: np.ndarray,
    candidate_indices: np.ndarray,
    candidate_visible: np.ndarray | None,
    camera: Camera,
    top_m: int,
) -> tuple[int, ...]:
    """Indices of up to `top_m` candidates nearest `aimed_uv_px` in this view, nearest first.

    candidates_uv_px: (N, 2) pixel positions of the numbered markers; candidate_indices: (N,) the
    numbers drawn on them; candidate_visible: (N,) bool, False for markers not drawn (behind the
    camera, outside the image); markers outside the image are skipped too. Ties break by the
    smaller index. A null aim gives no votes.
    """
    if aimed_uv_px is None:
        return ()
    uv = np.asarray(candidates_uv_px, dtype=np.float64).reshape(-1, 2)
    idx = np.asarray(candidate_indices).reshape(-1)
    ok = np.all(np.isfinite(uv), axis=1) & camera.contains_pixels(uv)
    if candidate_visible is not None:
        ok &= np.asarray(candidate_visible, dtype=bool).reshape(-1)
    if not ok.any():
        return ()
    d2 = np.sum((uv[ok] - np.asarray(aimed_uv_px, dtype=np.float64)) ** 2, axis=1)
    order = np.lexsort((idx[ok], d2))
    return tuple(int(i) for i in idx[ok][order][:top_m])
