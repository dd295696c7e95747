"""The pick-and-place object trajectory: lift the object, carry it above every obstacle, lower it
over the place, and let go there. Its timing is free (no binding range): the motion stage retimes it.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from zerodex.actions.errors import ActionError
from zerodex.actions.trajectory import TRANSFER, ObjectTrajectory
from zerodex.known_objects import KnownObject

#: Carry speed of the transfer (m/s) and its sample period (s).
TRANSFER_SPEED_M_S = 0.25
TRANSFER_DT_S = 0.05
#: Height the object is lifted to above everything it passes, and the release height above the place.
LIFT_CLEARANCE_M = 0.10
RELEASE_HEIGHT_M = 0.03


def transfer_trajectory(
    obj: KnownObject,
    place_xy_world: np.ndarray,
    place_top_z_m: float,
    others: Sequence[KnownObject] = (),
    speed_m_s: float = TRANSFER_SPEED_M_S,
    dt_s: float = TRANSFER_DT_S,
) -> ObjectTrajectory:
    """Lift `obj` straight up, carry it above the place, lower it to RELEASE_HEIGHT_M above
    `place_top_z_m` (its lowest point there), release.

    The travel height clears the object's start, the place and the top of every object in `others`
    by LIFT_CLEARANCE_M (the object's lowest point above the highest top); the object keeps its
    orientation. Samples are `speed_m_s * dt_s` apart along each straight segment; phases
    lift, carry, lower. The same geometry as the motion benchmark's former stand-in.
    """
    place = np.asarray(place_xy_world, dtype=np.float64).reshape(-1)
    if place.shape not in ((2,), (3,)) or not np.all(np.isfinite(place)):
        raise ActionError(f"transfer: place_xy_world must be a finite (2,) point, got {np.asarray(place_xy_world).tolist()}")
    if not np.isfinite(place_top_z_m):
        raise ActionError(f"transfer: place_top_z_m must be finite, got {place_top_z_m}")
    if not (speed_m_s > 0 and dt_s > 0):
        raise ActionError(f"transfer: speed_m_s and dt_s must be positive, got {speed_m_s}, {dt_s}")
    T0 = obj.T_world_obj
    lo, hi = object_bounds_world(obj)
    below = T0[2, 3] - lo[2]  # object origin above its lowest point
    z_end = float(place_top_z_m) + RELEASE_HEIGHT_M + below
    tops = [hi[2], float(place_top_z_m)] + [float(object_bounds_world(o)[1][2]) for o in others]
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


def object_bounds_world(obj: KnownObject) -> tuple[np.ndarray, np.ndarray]:
    """(3,) lowest and highest corners of the object's world-frame axis-aligned bounding box."""
    v = obj.mesh_world().vertices
    return v.min(axis=0), v.max(axis=0)
