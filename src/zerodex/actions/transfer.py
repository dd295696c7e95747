"""The pick-and-place object trajectory: lift the object, carry it above every obstacle, lower it
over the place, and let go there. Its timing is free (no binding range): the motion stage retimes it.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from zerodex.actions.errors import ActionError
from zerodex.actions.trajectory import TRANSFER, ObjectTrajectory
from zerodex.geometry.se3 import interpolate, rotation_angle_rad
from zerodex.known_objects import KnownObject

#: Carry speed of the transfer (m/s) and its sample period (s).
TRANSFER_SPEED_M_S = 0.25
TRANSFER_DT_S = 0.05
#: Height the object is lifted to above everything it passes, and the release height above the place.
LIFT_CLEARANCE_M = 0.10
RELEASE_HEIGHT_M = 0.03
#: Release height above a container's rim (m): an object put into a bin or a basket is dropped from
#: higher, so that the fingers and the wrist around it stay clear of the rim.
CONTAINER_RELEASE_HEIGHT_M = 0.08
#: An obstacle is under the carry when its horizontal bounds, grown by this margin (m), meet the
#: carried object's outline seen from above somewhere on its way.
PATH_MARGIN_M = 0.02


def transfer_trajectory(
    obj: KnownObject,
    place_xy_world: np.ndarray,
    place_top_z_m: float,
    others: Sequence[KnownObject] = (),
    speed_m_s: float = TRANSFER_SPEED_M_S,
    dt_s: float = TRANSFER_DT_S,
    release_height_m: float = RELEASE_HEIGHT_M,
) -> ObjectTrajectory:
    """Lift `obj` straight up, carry it above the place, lower it to `release_height_m` above
    `place_top_z_m` (its lowest point there), release.

    The travel height clears the place and the top of every object in `others` under the carry
    (`obstacles_under_path`) by LIFT_CLEARANCE_M (the object's lowest point above the highest
    top), and lifts the object by LIFT_CLEARANCE_M at least; the object keeps its orientation.
    Objects beside the path are left to the motion planner, which keeps the arm clear of them: a
    tall bottle at the side of the table does not raise the carry beyond the arm's reach. Samples are `speed_m_s * dt_s` apart along each straight segment; phases
    lift, carry, lower. The same geometry as the motion benchmark's former stand-in.
    """
    place = np.asarray(place_xy_world, dtype=np.float64).reshape(-1)
    if place.shape not in ((2,), (3,)) or not np.all(np.isfinite(place)):
        raise ActionError(f"transfer: place_xy_world must be a finite (2,) point, got {np.asarray(place_xy_world).tolist()}")
    if not np.isfinite(place_top_z_m):
        raise ActionError(f"transfer: place_top_z_m must be finite, got {place_top_z_m}")
    if not (speed_m_s > 0 and dt_s > 0):
        raise ActionError(f"transfer: speed_m_s and dt_s must be positive, got {speed_m_s}, {dt_s}")
    if not (np.isfinite(release_height_m) and release_height_m >= 0):
        raise ActionError(f"transfer: release_height_m must be finite and >= 0, got {release_height_m}")
    T0 = obj.T_world_obj
    lo, hi = object_bounds_world(obj)
    below = T0[2, 3] - lo[2]  # object origin above its lowest point
    z_end = float(place_top_z_m) + float(release_height_m) + below
    T_place = T0.copy()
    T_place[:2, 3] = place[:2]
    under = obstacles_under_path(obj, T0, T_place, others)
    tops = [float(place_top_z_m)] + [float(object_bounds_world(o)[1][2]) for o in under]
    z_travel = max(tops) + LIFT_CLEARANCE_M + below
    z_travel = max(z_travel, T0[2, 3] + LIFT_CLEARANCE_M, z_end)
    p0 = T0[:3, 3]
    corners = [
        p0,
        np.array([p0[0], p0[1], z_travel]),
        np.array([place[0], place[1], z_travel]),
        np.array([place[0], place[1], z_end]),
    ]
    points = [p0]
    phases = []
    for name, a, b in zip(("lift", "carry", "lower"), corners[:-1], corners[1:]):
        start = 0 if not phases else len(points)
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / (speed_m_s * dt_s))))
        points.extend(a + (b - a) * (i / n) for i in range(1, n + 1))
        phases.append((name, start, len(points)))
    traj = np.repeat(T0[None], len(points), axis=0)
    traj[:, :3, 3] = np.array(points)
    return ObjectTrajectory(traj, dt_s, None, TRANSFER, True, tuple(phases))


def obstacles_under_path(obj: KnownObject, T_from_world: np.ndarray, T_to_world: np.ndarray,
                         others: Sequence[KnownObject], margin_m: float = PATH_MARGIN_M) -> list[KnownObject]:
    """The objects of `others` the carried object passes over on its way from the pose
    `T_from_world` to `T_to_world` (position and orientation interpolated, as the carry turns it):
    those whose horizontal bounds, grown by `margin_m`, overlap the object's horizontal outline
    (the convex hull of its mesh seen from above) at some pose of the way."""
    hull = np.asarray(obj.mesh_obj.convex_hull.vertices, dtype=np.float64)
    A, B = np.asarray(T_from_world, dtype=np.float64), np.asarray(T_to_world, dtype=np.float64)
    turn = rotation_angle_rad(A, B)
    steps = max(2, int(math.ceil(np.linalg.norm(B[:2, 3] - A[:2, 3]) / 0.01)) + 1, int(math.ceil(turn / 0.05)) + 1)
    poses = interpolate(A, B, np.linspace(0.0, 1.0, steps))
    outlines = hull @ poses[:, :3, :3].transpose(0, 2, 1)[:, :, :2] + poses[:, None, :2, 3]  # (steps, V, 2)
    out = []
    for o in others:
        lo, hi = object_bounds_world(o)
        lo2, hi2 = lo[:2] - margin_m, hi[:2] + margin_m
        if any(outline_meets_box(P, lo2, hi2) for P in outlines):
            out.append(o)
    return out


def outline_meets_box(points_xy: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether the convex hull of the (V, 2) points meets the axis-aligned box [lo, hi] (separating
    axes: the box's two and the hull's edge normals)."""
    if np.any(points_xy.max(axis=0) < lo) or np.any(points_xy.min(axis=0) > hi):
        return False
    from scipy.spatial import ConvexHull, QhullError

    try:
        ring = points_xy[ConvexHull(points_xy).vertices]
    except (QhullError, ValueError):  # a flat outline: its bounds decided above
        return True
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    edges = np.roll(ring, -1, axis=0) - ring
    for n in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
        a, b = ring @ n, corners @ n
        if a.max() < b.min() or b.max() < a.min():
            return False
    return True


def object_bounds_world(obj: KnownObject) -> tuple[np.ndarray, np.ndarray]:
    """(3,) lowest and highest corners of the object's world-frame axis-aligned bounding box."""
    v = obj.mesh_world().vertices
    return v.min(axis=0), v.max(axis=0)
