"""Smooth tool motion through keyframes: quintic (minimum-jerk) segments between poses, with an
optional linear velocity at a keyframe (a strike that is still moving at impact), sampled at a
fixed rate. The scripted demonstrations of the built-in actions are made with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.actions.errors import ActionError
from zerodex.geometry.se3 import matrix_to_quat_wxyz, quat_wxyz_to_matrix, rigid_transform, slerp_wxyz


@dataclass(frozen=True, eq=False)
class Keyframe:
    """The tool at time `t_s`: pose T_world_tool (4, 4), and its linear velocity there (m/s, (3,);
    zero by default: the tool comes to rest)."""

    t_s: float
    T_world_tool: np.ndarray
    v_world_m_s: np.ndarray = (0.0, 0.0, 0.0)


def smooth_keyframes(keyframes: list[Keyframe], rate_hz: float) -> np.ndarray:
    """(N, 4, 4) poses at `rate_hz` from the first keyframe's time to the last's.

    Between consecutive keyframes the position follows the quintic with the keyframes' positions
    and velocities and zero acceleration at both ends (with zero velocities: the minimum-jerk
    profile), and the orientation the slerp along the minimum-jerk time scaling
    10 s^3 - 15 s^4 + 6 s^5 (at rest at every keyframe). Keyframe times must increase.
    """
    if len(keyframes) < 2:
        raise ActionError("keyframes: need at least two")
    if not rate_hz > 0:
        raise ActionError(f"keyframes: rate_hz must be positive, got {rate_hz}")
    times = np.array([k.t_s for k in keyframes], dtype=float)
    if np.any(np.diff(times) <= 0):
        raise ActionError(f"keyframes: times must increase, got {times.tolist()}")
    poses = [rigid_transform(k.T_world_tool, f"keyframe {i}") for i, k in enumerate(keyframes)]
    vels = [np.asarray(k.v_world_m_s, dtype=float).reshape(3) for k in keyframes]
    quats = [matrix_to_quat_wxyz(T[:3, :3]) for T in poses]
    n = int(round((times[-1] - times[0]) * rate_hz)) + 1
    t = times[0] + np.arange(n) / rate_hz
    out = np.tile(np.eye(4), (n, 1, 1))
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    for i, ti in enumerate(t):
        k = int(seg[i])
        T = times[k + 1] - times[k]
        s = float(np.clip((ti - times[k]) / T, 0.0, 1.0))
        out[i, :3, 3] = _quintic(poses[k][:3, 3], poses[k + 1][:3, 3], vels[k] * T, vels[k + 1] * T, s)
        out[i, :3, :3] = quat_wxyz_to_matrix(slerp_wxyz(quats[k], quats[k + 1], _min_jerk(s)))
    return out


def _min_jerk(s: float) -> float:
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def _quintic(p0: np.ndarray, p1: np.ndarray, v0: np.ndarray, v1: np.ndarray, s: float) -> np.ndarray:
    """Quintic Hermite in the unit parameter s: positions p0, p1, derivatives v0, v1 (per unit s),
    zero second derivative at both ends."""
    h00 = 1 - 10 * s**3 + 15 * s**4 - 6 * s**5
    h10 = s - 6 * s**3 + 8 * s**4 - 3 * s**5
    h01 = 10 * s**3 - 15 * s**4 + 6 * s**5
    h11 = -4 * s**3 + 7 * s**4 - 3 * s**5
    return h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1


def pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """4x4 from a rotation and a position."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=float)


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=float)


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float)
