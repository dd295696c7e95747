"""Approach and retreat: straight palm motions along the grasp's approach direction.

The approach direction is a unit vector in the palm frame, the palm's z axis (out of its front)
unless the grasp says otherwise (`zerodex.grasp.Grasp.approach_palm`: tilted so that the open hand
clears the object on the way in). The pregrasp pose is the grasp pose backed off `distance_m`
against it, with the same orientation; the approach runs from there to the grasp, the retreat from
the release pose back out the same way.
"""

from __future__ import annotations

import math

import numpy as np

from zerodex.motion.errors import MotionError

APPROACH_DISTANCE_M = 0.10
"""How far the pregrasp pose stands back from the grasp along the approach axis."""
APPROACH_STEP_M = 0.01
"""Spacing of the tracked poses of an approach or a retreat."""


def backed_off(T_world_palm: np.ndarray, distance_m: float, direction_palm: np.ndarray | None = None) -> np.ndarray:
    """The palm pose moved `distance_m` backwards along `direction_palm` (palm frame, unit; default
    its own z axis), orientation kept (4, 4)."""
    T = np.array(T_world_palm, dtype=np.float64)
    d = T[:3, 2] if direction_palm is None else T[:3, :3] @ _unit(direction_palm)
    T[:3, 3] -= distance_m * d
    return T


def approach_poses(
    T_world_palm_grasp: np.ndarray, distance_m: float = APPROACH_DISTANCE_M, step_m: float = APPROACH_STEP_M,
    direction_palm: np.ndarray | None = None,
) -> np.ndarray:
    """(N, 4, 4) palm poses from the pregrasp (first) to the grasp (last), `step_m` apart at most,
    along `direction_palm` (palm frame; default the palm's z)."""
    if distance_m < 0 or step_m <= 0:
        raise MotionError(f"approach: distance_m must be >= 0 and step_m > 0, got {distance_m}, {step_m}")
    n = max(1, int(math.ceil(distance_m / step_m)))
    return np.stack([backed_off(T_world_palm_grasp, distance_m * (1 - i / n), direction_palm) for i in range(n + 1)])


def retreat_poses(
    T_world_palm_release: np.ndarray, distance_m: float = APPROACH_DISTANCE_M, step_m: float = APPROACH_STEP_M,
    direction_palm: np.ndarray | None = None,
) -> np.ndarray:
    """(N, 4, 4) palm poses from the release pose (first) straight back out against `direction_palm`."""
    return approach_poses(T_world_palm_release, distance_m, step_m, direction_palm)[::-1].copy()


def _unit(v: np.ndarray) -> np.ndarray:
    d = np.asarray(v, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if not np.isfinite(norm) or norm < 1e-9:
        raise MotionError(f"approach: direction_palm must be a finite non-zero 3-vector, got {np.asarray(v).tolist()}")
    return d / norm
