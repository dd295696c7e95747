"""Estimated object poses settled on what they rest on.

A pose estimator's error (3 mm and 2 degrees in simulation) puts an object resting on the table a
few millimetres into it or above it; the planner then sees the carried object start inside its
support and refuses the lift. Every movable known object whose lowest point lies within
`SNAP_M` of the top of a support under it (the table, or a fixed object such as a stove) is moved
vertically so that its lowest point touches that top. Only the height changes: the estimate's
tilt stays, so the object touches at its lowest point and nowhere penetrates. An object over a
movable one that starts below it (food in a wok, a mug on a plate) is left as estimated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from zerodex.known_objects import KnownObject

#: Largest vertical correction (m): a gap or overlap bigger than this is not resting contact.
SNAP_M = 0.01
#: How far (m) a rider's estimated lowest point may lie under its container's (food estimated
#: 1 mm under a wok's bottom; the pose error is 3 mm).
RIDER_TOLERANCE_M = 0.005


@dataclass(frozen=True)
class Settled:
    """One object moved: its name, the support it rests on and the vertical shift (m, up positive)."""

    name: str
    support: str
    shift_m: float


def settle_on_supports(known: Sequence[KnownObject], snap_m: float = SNAP_M) -> tuple[tuple[KnownObject, ...], tuple[Settled, ...]]:
    """The known objects with each movable one resting on its support, and what moved."""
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
        shift = best[0] - float(lo[2])
        T = obj.T_world_obj.copy()
        T[2, 3] += shift
        out.append(KnownObject(obj.name, obj.category, obj.mesh_obj, T, fixed=obj.fixed))
        if shift != 0.0:
            moved.append(Settled(obj.name, best[1], shift))
    return tuple(out), tuple(moved)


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
