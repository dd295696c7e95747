"""Approach and retreat: straight palm motions along the palm's approach axis (its z axis).

The pregrasp pose is the grasp pose backed off `distance_m` along -z (out of the palm's front);
the approach runs from there to the grasp, the retreat from the release pose back out.
"""

from __future__ import annotations

import math

import numpy as np

from zerodex.motion.errors import MotionError

APPROACH_DISTANCE_M = 0.10
"""How far the pregrasp pose stands back from the grasp along the approach axis."""
APPROACH_STEP_M = 0.01
"""Spacing of the tracked poses of an approach or a retreat."""


def backed_off(T_world_palm: np.ndarray, distance_m: float) -> np.ndarray:
    """The palm pose moved `distance_m` backwards along its own z axis (4, 4)."""
    T = np.array(T_world_palm, dtype=np.float64)
    T[:3, 3] -= distance_m * T[:3, 2]
    return T


def approach_poses(
    T_world_palm_grasp: np.ndarray, distance_m: float = APPROACH_DISTANCE_M, step_m: float = APPROACH_STEP_M
) -> np.ndarray:
    """(N, 4, 4) palm poses from the pregrasp (first) to the grasp (last), `step_m` apart at most."""
    if distance_m < 0 or step_m <= 0:
        raise MotionError(f"approach: distance_m must be >= 0 and step_m > 0, got {distance_m}, {step_m}")
    n = max(1, int(math.ceil(distance_m / step_m)))
    return np.stack([backed_off(T_world_palm_grasp, distance_m * (1 - i / n)) for i in range(n + 1)])


def retreat_poses(
    T_world_palm_release: np.ndarray, distance_m: float = APPROACH_DISTANCE_M, step_m: float = APPROACH_STEP_M
) -> np.ndarray:
    """(N, 4, 4) palm poses from the release pose (first) straight back out along -z."""
    return approach_poses(T_world_palm_release, distance_m, step_m)[::-1].copy()
