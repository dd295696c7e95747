"""Estimated object poses settled on what they rest on.

A pose estimator's error (3 mm and 2 degrees in simulation) puts an object resting on the table a
few millimetres into it or above it, and tilts it: a 30 cm broom tilted 2 degrees has one end 10 mm
higher than the other, which is more than the 2 mm its bristles skim the table by in a sweep.
Every movable known object whose lowest point lies within `SNAP_M` of the top of a support under it
(the table, or a fixed object such as a stove) is settled on that top:

1. Levelled (`level=True`; off in the task pipeline by default, `PipelineSettings.level_resting`,
   since it lost 4 of 70 tuning episodes, docs/tasks.md): when its convex hull has a face turned down within `LEVEL_MAX_DEG` of straight down
   and of at least `LEVEL_MIN_AREA_SHARE` of the hull's area (the largest such face: what a rigid
   object resting on a plane stands on), the object is turned about that face's centre by the
   least rotation that makes the face horizontal. Round objects (an apple, a ball of paper) have
   no such face and keep the estimate's tilt. The turn about the vertical (the heading) is kept.
2. Moved vertically so that its lowest point touches the top.

An object over a movable one that starts below it (food in a wok, a mug on a plate) is left as
estimated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from zerodex.geometry.se3 import shortest_arc
from zerodex.known_objects import KnownObject

#: Largest vertical correction (m): a gap or overlap bigger than this is not resting contact.
SNAP_M = 0.01
#: Largest tilt (deg) of a resting face that is levelled: the estimator's 2 degrees and a margin;
#: a round object's lowest faces lie 5-10 degrees off and are far smaller than the share below.
LEVEL_MAX_DEG = 5.0
#: Smallest share of the hull's area a face must have to be what the object rests on (the
#: scenarios' resting faces: 6 % for a wok's foot ring to 46 % for a wrapper; a sphere's faces
#: under 1 %).
LEVEL_MIN_AREA_SHARE = 0.03
#: How far (m) a rider's estimated lowest point may lie under its container's (food estimated
#: 1 mm under a wok's bottom; the pose error is 3 mm).
RIDER_TOLERANCE_M = 0.005


@dataclass(frozen=True)
class Settled:
    """One object moved: its name, the support it rests on, the vertical shift (m, up positive) of
    its lowest point and the tilt (deg) it was levelled by."""

    name: str
    support: str
    shift_m: float
    tilt_deg: float = 0.0


def settle_on_supports(known: Sequence[KnownObject], snap_m: float = SNAP_M,
                       level: bool = False) -> tuple[tuple[KnownObject, ...], tuple[Settled, ...]]:
    """The known objects with each movable one resting on its support (levelled on the face it
    rests on first when `level`), and what moved."""
    bounds = {o.name: _bounds(o) for o in known}
    supports = [o for o in known if o.fixed]
    out: list[KnownObject] = []
    moved: list[Settled] = []
    for obj in known:
        if obj.fixed:
            out.append(obj)
            continue
        lo, hi = bounds[obj.name]
        centre = 0.5 * (lo[:2] + hi[:2])
        if _inside_another(obj, centre, lo, known, bounds):
            out.append(obj)  # it rests in or on a movable object (food in a wok), not on a support
            continue
        best = _support_below(centre, float(lo[2]), supports, bounds, snap_m)
        if best is None:
            out.append(obj)
            continue
        T, tilt = level_on_resting_face(obj) if level else (np.array(obj.T_world_obj, dtype=np.float64), 0.0)
        lowest = float((obj.mesh_obj.vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min())
        shift = best[0] - lowest
        T[2, 3] += shift
        out.append(KnownObject(obj.name, obj.category, obj.mesh_obj, T, fixed=obj.fixed))
        if shift != 0.0 or tilt != 0.0:
            moved.append(Settled(obj.name, best[1], best[0] - float(lo[2]), tilt))
    return tuple(out), tuple(moved)


def level_on_resting_face(obj: KnownObject, max_deg: float = LEVEL_MAX_DEG,
                          min_area_share: float = LEVEL_MIN_AREA_SHARE) -> tuple[np.ndarray, float]:
    """`obj`'s pose (4, 4) turned so that the face it rests on is horizontal, and the turn (deg; 0
    and the pose unchanged when its hull has no face turned down within `max_deg` of at least
    `min_area_share` of its area). The face: the largest such group of coplanar hull faces; the
    turn: the least rotation taking its normal to straight down, about its centre."""
    T = np.array(obj.T_world_obj, dtype=np.float64)
    hull = obj.mesh_obj.convex_hull
    R = T[:3, :3]
    normals = hull.face_normals @ R.T
    areas = hull.area_faces
    grouped = [np.asarray(f, dtype=int) for f in hull.facets]
    seen = np.zeros(len(hull.faces), dtype=bool)
    for g in grouped:
        seen[g] = True
    groups = grouped + [np.array([i]) for i in np.flatnonzero(~seen)]
    cos_max = np.cos(np.radians(max_deg))
    best: tuple[float, np.ndarray] | None = None
    for g in groups:
        area = float(areas[g].sum())
        n = (areas[g, None] * normals[g]).sum(axis=0)
        n /= max(float(np.linalg.norm(n)), 1e-12)
        if -n[2] >= cos_max and area >= min_area_share * hull.area and (best is None or area > best[0]):
            best = (area, g)
    if best is None:
        return T, 0.0
    g = best[1]
    n = (areas[g, None] * normals[g]).sum(axis=0)
    n /= np.linalg.norm(n)
    off_down = float(np.hypot(n[0], n[1]))  # sine of the face's tilt
    if off_down < 1e-12:
        return T, 0.0
    R_fix = shortest_arc(n, np.array([0.0, 0.0, -1.0]))
    angle = float(np.degrees(np.arctan2(off_down, -n[2])))
    face_vertices = np.unique(hull.faces[g].ravel())
    pivot = (hull.vertices[face_vertices] @ R.T + T[:3, 3]).mean(axis=0)
    out = np.eye(4)
    out[:3, :3] = R_fix @ R
    out[:3, 3] = R_fix @ (T[:3, 3] - pivot) + pivot
    return out, angle


def support_under(name: str, known: Sequence[KnownObject], snap_m: float = SNAP_M) -> KnownObject | None:
    """The fixed known object that the object `name` rests on (the table, or a stove a wok stands
    on): the highest one under its footprint's centre whose top lies within `snap_m` of its lowest
    point; None when it rests on none (held, or on a movable object)."""
    bounds = {o.name: _bounds(o) for o in known}
    if name not in bounds:
        return None
    lo, hi = bounds[name]
    supports = [o for o in known if o.fixed and o.name != name]
    best = _support_below(0.5 * (lo[:2] + hi[:2]), float(lo[2]), supports, bounds, snap_m)
    return None if best is None else next(o for o in supports if o.name == best[1])


def _support_below(centre_xy: np.ndarray, lowest_z: float, supports: Sequence[KnownObject],
                   bounds: dict[str, tuple[np.ndarray, np.ndarray]], snap_m: float) -> tuple[float, str] | None:
    """(top z, name) of the highest support under `centre_xy` whose top lies within `snap_m` of
    `lowest_z`, or None."""
    best: tuple[float, str] | None = None
    for sup in supports:
        slo, shi = bounds[sup.name]
        if not (slo[0] <= centre_xy[0] <= shi[0] and slo[1] <= centre_xy[1] <= shi[1]):
            continue
        if abs(lowest_z - float(shi[2])) <= snap_m and (best is None or shi[2] > best[0]):
            best = (float(shi[2]), sup.name)
    return best


def riders_of(name: str, known: Sequence[KnownObject]) -> frozenset[str]:
    """Movable objects that rest in or on the movable object `name` (food in a wok, a mug on a
    tray): smaller than it across, their centre over its footprint, their lowest point between its
    lowest point (less `RIDER_TOLERANCE_M`, the pose estimates' error) and its top. They travel
    with it when it is carried (`motion.plan_manipulation`'s riders)."""
    bounds = {o.name: _bounds(o) for o in known}
    if name not in bounds:
        return frozenset()
    clo, chi = bounds[name]
    out = set()
    for other in known:
        if other.fixed or other.name == name:
            continue
        lo, hi = bounds[other.name]
        centre = 0.5 * (lo[:2] + hi[:2])
        smaller = np.all(hi[:2] - lo[:2] < chi[:2] - clo[:2])
        if (smaller and clo[0] <= centre[0] <= chi[0] and clo[1] <= centre[1] <= chi[1]
                and clo[2] - RIDER_TOLERANCE_M < lo[2] < chi[2]):
            out.add(other.name)
    return frozenset(out)


def _inside_another(obj: KnownObject, centre_xy: np.ndarray, lo: np.ndarray, known: Sequence[KnownObject],
                    bounds: dict[str, tuple[np.ndarray, np.ndarray]]) -> bool:
    """Whether `obj` lies over another movable object that starts below it (in a bowl, on a plate)."""
    for other in known:
        if other.fixed or other.name == obj.name:
            continue
        olo, ohi = bounds[other.name]
        if olo[0] <= centre_xy[0] <= ohi[0] and olo[1] <= centre_xy[1] <= ohi[1] and olo[2] < lo[2] - 1e-3:
            return True
    return False


def _bounds(obj: KnownObject) -> tuple[np.ndarray, np.ndarray]:
    v = obj.mesh_world().vertices
    return v.min(axis=0), v.max(axis=0)
