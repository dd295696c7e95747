"""The pinch template: objects lying low on the table (a hammer's handle on its side, a flat wrapper).

A low object leaves no room under it for a wrap, and a hand that keeps its clearance from the table
cannot reach its sides. People pick such an object from above: the palm over it, the fingertips
on the table top beside it, the thumb on one side and two or more fingers on the other, pinching
it as they close. `sample_pinch_grasps` does that:

- the region is low when its highest point lies less than `PinchSettings.max_region_height_m`
  above the support (`is_low_region`);
- its footprint on the support gives a long and a narrow axis (the narrow one the direction in which
  the footprint's convex outline is thinnest); surface points spread over the central half of the region along the long axis
  (farthest-point sampling), each moved midway across the footprint's strip through it, are the
  pinch centres, each at half the region's local height above the support;
- the palm's approach axis (+z) points down the support's normal, straight or tilted by
  `tilts_deg` about the long axis; its finger axis (+x) lies along the narrow axis turned by
  `yaws_deg` about the normal (both ways), so that the fingers close across the narrow side towards
  the thumb; the palm is placed so that the hand's own pinch point (between the index and middle
  fingertips half closed and the thumb tip) lies on the centre;
- the open hand is raised until its fingertips are `pregrasp_tip_gap_m` above the lowest the
  closed ones may go (2 mm above the table by default: the approach ends clear of it);
- the fingers close with the support in tip contact (`SupportPlane.with_tip_contact`: fingertips may
  touch the table, the palm and proximal links keep the clearance) and slide the hand up as a blocked
  fingertip would (`closing.close_with_lift`);
- the squeeze of a finger whose tip rests on the table is cut back so that kinematically it stays
  within the tip depth (`closing.limit_squeeze_on_support`);
- candidates are scored as the cylindrical template's (`template._score_terms`: the protocol's touch
  gate first), plus a small preference for the lowest lift.

The six-axis validation is unchanged (floating hand, no table).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from zerodex.grasp.closing import ClosingSettings, LiftSettings, close_with_lift, limit_squeeze_on_support
from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp
from zerodex.geometry.surface_sampling import farthest_point_indices
from zerodex.grasp.hand_model import FINGER_NAMES, command_from_normalized
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.support import SupportPlane
from zerodex.grasp.template import _contacts, _score_terms
from zerodex.grasp.validation import ValidationProtocol

#: Weight of the lift term: minus this per centimetre the palm was raised by sliding fingertips.
LIFT_WEIGHT = 0.2
NEAR_M = 0.015
"""Neighbourhood (m) of a pinch centre along the footprint: the strip whose two sides the pinch
meets, the points whose highest gives the local height, the least half-width of the central band."""


@dataclass(frozen=True)
class PinchSettings:
    """The pinch template's grid.

    max_region_height_m: a region whose highest point is lower than this above the support is low;
    centres: pinch centres spread over the central part of the region along its long axis
    (`central_share` of its length, at least `NEAR_M` either way), each moved midway across the
    footprint; yaws_deg: turns of the finger axis about the
    support's normal from the narrow axis (each also reversed, +180 degrees); tilts_deg: tilts of the
    approach axis from straight down, about the long axis (both ways for a non-zero tilt);
    thumb_rotations_01 / thumb_bends_01: the thumb's pregrasp (normalized; bent a little so that
    its tip starts above the table); finger_pregrasp_01: the four fingers' pregrasp;
    drops_m: how far below the centre the pinch point starts (the closing lifts it as needed);
    tip_depth_m: how deep a fingertip may sink into the support (0: it may touch it, no more; the
    1.5 mm of `grasp.support.DEFAULT_TIP_DEPTH_M` had the executed fingertips press the table with 10 N m at the
    arm's shoulder, 2.5 times the collision monitor's limit: throw_away_trash tuning seeds 104, 107);
    pregrasp_tip_gap_m: the open hand arrives with its fingertips at least this far above the
    lowest the closed ones may go (-tip_depth_m; with the defaults 2 mm above the support), and the
    closing brings them down.
    """

    max_region_height_m: float = 0.07
    centres: int = 3
    central_share: float = 0.5
    yaws_deg: tuple[float, ...] = (0.0, 30.0, -30.0)
    tilts_deg: tuple[float, ...] = (0.0, 25.0)
    thumb_rotations_01: tuple[float, ...] = (0.6, 1.0)
    thumb_bends_01: tuple[float, ...] = (0.2, 0.5, 0.65)
    finger_pregrasp_01: float = 0.0
    drops_m: tuple[float, ...] = (0.0,)
    max_pregrasp_penetration_m: float = 0.001
    tip_depth_m: float = 0.0
    pregrasp_tip_gap_m: float = 0.002
    closing: ClosingSettings = ClosingSettings()
    lift: LiftSettings = LiftSettings()
    protocol: ValidationProtocol = ValidationProtocol()
    seed: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.pregrasp_tip_gap_m) and 0.0 <= self.pregrasp_tip_gap_m <= 0.01):
            raise GraspError(f"pinch settings: pregrasp_tip_gap_m must lie in [0, 0.01] m, got {self.pregrasp_tip_gap_m}")


@dataclass(frozen=True)
class PinchResult:
    """The sampler's output: the grasps (closed candidates, best first, none validated), counts
    (poses tried, rejected before closing) and the wall time (s)."""

    grasps: tuple[Grasp, ...]
    poses_tried: int
    rejected: int
    generate_s: float


def region_height_m(points_obj: np.ndarray, support: SupportPlane) -> float:
    """The highest region point's height above the support (m)."""
    return float(support.height_m(points_obj).max())


def is_low_region(points_obj: np.ndarray, support: SupportPlane | None,
                  settings: PinchSettings = PinchSettings()) -> bool:
    """Whether a region lies low on the support (no support: never)."""
    return support is not None and region_height_m(points_obj, support) < settings.max_region_height_m


def footprint_axes(points_obj: np.ndarray, support: SupportPlane) -> tuple[np.ndarray, np.ndarray]:
    """(long, narrow): unit axes in the support's plane (object frame) along which the region's
    footprint is longest and narrowest. The narrow axis is the normal of the footprint's
    convex-hull edge across which the footprint is thinnest (the minimum-width direction, exact
    for a convex outline); the principal axes of the points only where they span no area. A few
    corner points of a slab give principal axes along its diagonal, a thinnest direction does not."""
    from scipy.spatial import ConvexHull, QhullError

    up = support.normal_obj
    p = points_obj - np.outer(points_obj @ up, up)
    centred = p - p.mean(axis=0)
    w, V = np.linalg.eigh(centred.T @ centred)
    long = V[:, 2] - (V[:, 2] @ up) * up
    long /= np.linalg.norm(long)
    e1, e2 = long, np.cross(up, long)
    flat = np.column_stack([centred @ e1, centred @ e2])
    try:
        hull = flat[ConvexHull(flat).vertices]
    except (QhullError, ValueError):
        return long, e2
    best = None
    for k in range(len(hull)):
        edge = hull[(k + 1) % len(hull)] - hull[k]
        if np.linalg.norm(edge) < 1e-9:
            continue
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
        width = float(np.ptp(hull @ normal))
        if best is None or width < best[0]:
            best = (width, normal)
    if best is None:
        return long, e2
    narrow = best[1][0] * e1 + best[1][1] * e2
    narrow /= np.linalg.norm(narrow)
    return np.cross(narrow, up), narrow


def pinch_point_palm(q6_rad: np.ndarray, scene: GraspScene) -> np.ndarray:
    """(3,) the hand's pinch point in the palm frame: the mean of the index and middle fingertips half
    closed and the thumb tip bent to 0.7 at the command's thumb rotation."""
    lim = np.asarray(q6_rad, dtype=np.float64)
    rot = float(lim[5])
    half = command_from_normalized(np.array([0.5, 0.5, 0.5, 0.5, 0.7, 0.0]))
    half[5] = rot
    tips = scene.hand.fingertips_world(np.eye(4), half)
    idx = {f: i for i, f in enumerate(FINGER_NAMES)}
    return (tips[idx["index"]] + tips[idx["middle"]]) / 4.0 + tips[idx["thumb"]] / 2.0


def pinch_centres(points_obj: np.ndarray, support: SupportPlane,
                  settings: PinchSettings = PinchSettings()) -> list[np.ndarray]:
    """The pinch centres (object frame), each at half the local height above the support: region
    points spread over the central part along the long axis, each moved midway across the strip
    of the footprint through it."""
    p = _points(points_obj)
    up = support.normal_obj
    long, narrow = footprint_axes(p, support)
    rng = np.random.default_rng(settings.seed)
    heights = support.height_m(p)
    flat = p - np.outer(p @ up, up)
    along, across = flat @ long, flat @ narrow
    middle = 0.5 * (along.min() + along.max())
    half_band = max(settings.central_share * 0.5 * (along.max() - along.min()), NEAR_M)
    band = np.flatnonzero(np.abs(along - middle) <= half_band)
    if len(band) == 0:  # the region's points lie at its two ends: start from the one nearest the middle
        band = np.argsort(np.abs(along - middle))[:1]
    chosen = band[farthest_point_indices(p[band], min(settings.centres, len(band)), rng)]
    out = []
    for j in chosen:
        # midway across the footprint where the point lies along it: the fingers and the thumb
        # meet the two sides at once (a corner of a wrapper is no place to pinch it across)
        strip = np.abs(along - along[j]) <= NEAR_M
        lo, hi = float(across[strip].min()), float(across[strip].max())
        shift = (0.5 * (lo + hi) - across[j]) * narrow
        near = np.linalg.norm(flat - (flat[j] + shift), axis=1) <= NEAR_M
        top = float(heights[near].max()) if near.any() else float(heights[j])
        out.append(p[j] + shift - (heights[j] - 0.5 * top) * up)
    return out


def _orientations(support: SupportPlane, long: np.ndarray, narrow: np.ndarray, yaws_deg: tuple[float, ...],
                  tilts_deg: tuple[float, ...]) -> list[tuple[np.ndarray, float, float]]:
    """Palm rotations (object frame) with their yaw and tilt (deg): approach down the support's
    normal tilted about the long axis, fingers along the narrow axis turned by the yaw (and reversed)."""
    up = support.normal_obj
    out = []
    for tilt in sorted({t * s for t in tilts_deg for s in (1.0, -1.0)}):
        for yaw in yaws_deg:
            for flip in (0.0, 180.0):
                a = np.radians(yaw + flip)
                x = np.cos(a) * narrow + np.sin(a) * long
                b = np.radians(tilt)
                z = _rotate(-up, long, b)
                x = _rotate(x, long, b)
                x = x - (x @ z) * z
                x /= np.linalg.norm(x)
                out.append((np.column_stack([x, np.cross(z, x), z]), (yaw + flip) % 360, tilt))
    return out


def pinch_poses(points_obj: np.ndarray, support: SupportPlane, pinch_palm: np.ndarray,
                settings: PinchSettings = PinchSettings()) -> list[tuple[np.ndarray, str]]:
    """Palm poses `T_obj_palm` of the pinch template with labels, for one hand pinch point
    `pinch_palm` (palm frame)."""
    p = _points(points_obj)
    up = support.normal_obj
    long, narrow = footprint_axes(p, support)
    poses = []
    for i, centre in enumerate(pinch_centres(p, support, settings)):
        for R, yaw, tilt in _orientations(support, long, narrow, settings.yaws_deg, settings.tilts_deg):
            for drop in settings.drops_m:
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = centre - drop * up - R @ pinch_palm
                poses.append((T, f"pinch q{i} yaw{yaw:.0f} tilt{tilt:.0f} drop{drop * 1000:.0f}mm"))
    return poses


def sample_pinch_grasps(scene: GraspScene, points_obj: np.ndarray, support: SupportPlane,
                        settings: PinchSettings = PinchSettings(),
                        pose_filter: Callable[[np.ndarray], bool] | None = None) -> PinchResult:
    """Pinch grasps of `scene`'s object on a low region (object frame), best first, scored as the
    template's (`_score_terms`) minus `LIFT_WEIGHT` per cm of lift. `support` is the table (its
    clearance is kept by the palm and proximal links; the fingertips may touch it, `tip_depth_m`
    deep at most). pose_filter: palm poses it answers False for are skipped, at the pose where
    closing ends as well."""
    t0 = time.perf_counter()
    p = _points(points_obj)
    tip_support = support.with_tip_contact(settings.tip_depth_m)
    # the open hand's tips `pregrasp_tip_gap_m` above the lowest the closed ones may go (-tip_depth_m)
    shift = max(settings.pregrasp_tip_gap_m - settings.tip_depth_m, 0.0)
    arrive_support = SupportPlane(support.normal_obj, support.offset_m + shift, max(support.clearance_m - shift, 0.0),
                                  max(settings.tip_depth_m - settings.pregrasp_tip_gap_m, 0.0))
    vertices = np.concatenate([h.vertices for h in scene.object.hulls_obj])
    centre, size = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0)), scene.object.size_m
    grasps: list[Grasp] = []
    tried = rejected = 0

    def consider(T: np.ndarray, q_pre: np.ndarray, label: str) -> None:
        nonlocal tried, rejected
        tried += 1
        T = raise_to_clear(scene, T, q_pre, arrive_support)
        if T is None or (pose_filter is not None and not pose_filter(T)):
            rejected += 1
            return
        scene.set_grasp(T, q_pre)
        if min(scene.distances(distmax=0.01).values()) < -settings.max_pregrasp_penetration_m:
            rejected += 1
            return
        lifted = close_with_lift(scene, T, q_pre, tip_support, settings.closing, settings.lift,
                                 settings.protocol.min_fingers_touching)
        if lifted is None or (pose_filter is not None and lifted.lift_m > 0 and not pose_filter(lifted.T_obj_palm)):
            rejected += 1
            return
        closed = lifted.closing
        q_squeeze = limit_squeeze_on_support(scene, lifted.T_obj_palm, closed.q_grasp_rad, closed.q_squeeze_rad,
                                             tip_support)
        scene.set_grasp(lifted.T_obj_palm, closed.q_grasp_rad)
        dist = scene.distances(distmax=0.01)
        contacts = tuple(_contacts(scene, dist))
        touching = [f for f in FINGER_NAMES if dist[f] <= settings.protocol.touch_tolerance_m]
        penetration = max(0.0, -min(dist.values()))
        terms = _score_terms(touching, dist["palm"], contacts, penetration, centre, size, settings.protocol)
        terms["palm_seat"] = 0.0  # a pinch does not seat the palm
        terms["lift"] = -LIFT_WEIGHT * 100.0 * lifted.lift_m
        grasps.append(Grasp(scene.object.name, lifted.T_obj_palm, q_pre, closed.q_grasp_rad,
                            q_squeeze, contacts, "pinch", float(sum(terms.values())), terms, None,
                            f"{label} lift{lifted.lift_m * 1000:.1f}mm"))

    for rot in settings.thumb_rotations_01:
        for bend in settings.thumb_bends_01:
            f = settings.finger_pregrasp_01
            q_pre = command_from_normalized(np.array([f, f, f, f, bend, rot]))
            pinch = pinch_point_palm(q_pre, scene)
            for T, label in pinch_poses(p, support, pinch, settings):
                consider(T, q_pre, f"{label} t{rot:.1f}b{bend:.1f}")
    grasps.sort(key=lambda g: -g.score)
    return PinchResult(tuple(grasps), tried, rejected, time.perf_counter() - t0)


def raise_to_clear(scene: GraspScene, T_obj_palm: np.ndarray, q6_rad: np.ndarray, support: SupportPlane,
                   max_raise_m: float = 0.05) -> np.ndarray | None:
    """`T_obj_palm` raised along the support's normal just enough that the hand at `q6_rad` keeps
    the support's rule (two secant steps on the measured heights; the rule re-checked), or None
    when that takes more than `max_raise_m`."""
    T = np.array(T_obj_palm, dtype=np.float64)
    up = support.normal_obj
    tip_floor = -support.tip_depth_m if support.tip_depth_m is not None else support.clearance_m
    total = 0.0
    for _ in range(3):
        scene.set_grasp(T, q6_rad)
        rest, tips = scene.lowest_heights_m(support)
        lack = max(support.clearance_m - rest, tip_floor - tips, 0.0)
        if lack <= 0.0:
            return T
        step = lack + 1e-4
        total += step
        if total > max_raise_m:
            return None
        T[:3, 3] += step * up
    scene.set_grasp(T, q6_rad)
    return T if scene.hand_clears(support) else None


def _rotate(v: np.ndarray, axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """`v` turned by `angle_rad` about the unit `axis` (Rodrigues)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return v * c + np.cross(axis, v) * s + axis * (axis @ v) * (1.0 - c)


def _points(a: np.ndarray) -> np.ndarray:
    p = np.asarray(a, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 3 or not np.all(np.isfinite(p)):
        raise GraspError(f"pinch template: region points must be a finite (N >= 3, 3) array, got shape {p.shape}")
    return p
