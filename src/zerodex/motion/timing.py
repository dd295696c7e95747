"""Time parameterisation: joint paths become trajectories sampled at the control rate.

A free segment (transit, approach, lift, carry of a transfer, retreat) is re-timed by toppra,
time-optimal under the xArm7's joint velocity and acceleration limits, starting and ending at
rest. A binding segment (a skill whose timing is the point: a wok toss, a hammer strike) keeps
its own timing and is only checked: faster than the limits is `too_fast`, at its first waypoint.

Output: `TimedTrajectory(t_s, q_rad, qd_rad_s)` sampled every 1 / control_rate_hz seconds
(`CONTROL_RATE_HZ` = 100 Hz, the rate the xArm's servo mode suggests), the last sample at the
segment's end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import ArmLimits

CONTROL_RATE_HZ = 100.0
"""Samples per second of a timed trajectory (xArm servo mode: 100 Hz suggested, 250 Hz at most)."""
DENSIFY_STEP_RAD = 0.05
"""A piecewise-linear path gets vertices at most this far apart (per joint) before toppra fits its
spline through them, so the spline stays within millimetres of the checked segments."""
TOPPRA_SHARE = 0.9
"""toppra is given this share of the limits: it meets its constraints on a grid of path points,
and between them (at the spline's corners) the sampled trajectory can exceed them by a few %."""
LIMIT_SLACK = 1.0
"""Slack on the limits when a timed trajectory is verified (none: the limits themselves)."""


@dataclass(frozen=True)
class TimedTrajectory:
    """t_s (N,) from 0, q_rad (N, 7), qd_rad_s (N, 7); `binding` when the timing is the skill's."""

    t_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    binding: bool = False

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        q = np.asarray(self.q_rad, dtype=np.float64)
        qd = np.asarray(self.qd_rad_s, dtype=np.float64)
        if t.ndim != 1 or len(t) == 0 or q.shape != (len(t), 7) or qd.shape != (len(t), 7):
            raise MotionError(f"timed trajectory: expected t (N,), q and qd (N, 7); got {t.shape}, {q.shape}, {qd.shape}")
        if np.any(np.diff(t) <= 0):
            raise MotionError("timed trajectory: sample times must increase")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "q_rad", q)
        object.__setattr__(self, "qd_rad_s", qd)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def shifted(self, dt_s: float) -> TimedTrajectory:
        return TimedTrajectory(self.t_s + dt_s, self.q_rad, self.qd_rad_s, self.binding)


def time_free_path(
    q_path_rad: np.ndarray, limits: ArmLimits, control_rate_hz: float = CONTROL_RATE_HZ,
    clip_to_limits: bool = False,
) -> TimedTrajectory:
    """Time-optimal timing of a piecewise-linear joint path (N, 7) under `limits`, at rest at both
    ends, sampled at `control_rate_hz`. A path of one configuration (or of identical ones) gives
    a single sample. The cubic spline through a path that runs along a joint limit overshoots it
    between waypoints (up to 5 mrad); `clip_to_limits` holds such samples at the limit (the
    transits: the executor refuses a sample past a limit), else the caller checks them (the
    tracked segments: a grasp whose carry runs along a limit is rejected, docs/motion.md)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    path = _densify(_check_path(q_path_rad))
    if len(path) == 1:
        return TimedTrajectory(np.zeros(1), path, np.zeros((1, 7)))
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    s = chord / chord[-1]
    spline = ta.SplineInterpolator(s, path)
    v = TOPPRA_SHARE * limits.velocity_rad_s
    a = TOPPRA_SHARE * limits.acceleration_rad_s2
    vlim = np.stack([-v, v], axis=1)
    alim = np.stack([-a, a], axis=1)
    grid = np.linspace(0.0, 1.0, max(50, min(400, 4 * len(path))))
    instance = algo.TOPPRA(
        [constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
        spline, gridpoints=grid, parametrizer="ParametrizeConstAccel",
    )
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise MotionError("time parameterisation: toppra found no feasible timing for a path at rest at both ends")
    duration = float(traj.duration)
    n = max(2, int(math.ceil(duration * control_rate_hz)) + 1)
    t = np.minimum(np.arange(n) / control_rate_hz, duration)
    t[-1] = duration
    if n > 2 and t[-2] >= t[-1]:
        t = np.delete(t, -2)
    q = np.asarray(traj(t), dtype=np.float64)
    qd = np.asarray(traj(t, 1), dtype=np.float64)
    if clip_to_limits:
        q = np.clip(q, limits.lower_rad, limits.upper_rad)
    q[0], q[-1] = path[0], path[-1]
    qd[0], qd[-1] = 0.0, 0.0
    return TimedTrajectory(t, q, qd)


def time_binding(
    t_s: np.ndarray, q_rad: np.ndarray, limits: ArmLimits, control_rate_hz: float = CONTROL_RATE_HZ
) -> TimedTrajectory | Infeasible:
    """Keep a segment's own timing (t_s (N,), q_rad (N, 7)), resampled at `control_rate_hz`;
    `too_fast` at the first waypoint whose velocity or acceleration exceeds the limits (the
    acceleration limit of a skill: `ArmLimits.skill_acceleration_rad_s2`)."""
    t = np.asarray(t_s, dtype=np.float64)
    q = _check_path(q_rad)
    if t.shape != (len(q),) or np.any(np.diff(t) <= 0):
        raise MotionError(f"binding segment: t_s must be ({len(q)},) and increasing")
    if len(q) == 1:
        return TimedTrajectory(t - t[0], q, np.zeros((1, 7)), binding=True)
    qd = np.gradient(q, t, axis=0)
    over_v = np.abs(qd) > limits.velocity_rad_s * (1 + 1e-9)
    if np.any(over_v):
        k, j = np.argwhere(over_v)[0]
        return Infeasible("too_fast", int(k), detail=f"joint{j + 1} at {abs(qd[k, j]):.2f} rad/s (limit {limits.velocity_rad_s[j]:.2f})")
    if len(q) > 2:
        qdd = np.gradient(qd, t, axis=0)
        over_a = np.abs(qdd) > limits.skill_acceleration_rad_s2 * (1 + 1e-9)
        if np.any(over_a):
            k, j = np.argwhere(over_a)[0]
            return Infeasible(
                "too_fast", int(k),
                detail=f"joint{j + 1} at {abs(qdd[k, j]):.1f} rad/s^2 (limit {limits.skill_acceleration_rad_s2[j]:.1f})",
            )
    t0 = t - t[0]
    n = int(math.floor(t0[-1] * control_rate_hz + 1e-9)) + 1
    ts = np.arange(n) / control_rate_hz
    if ts[-1] < t0[-1] - 1e-9:
        ts = np.append(ts, t0[-1])
    qs = np.stack([np.interp(ts, t0, q[:, j]) for j in range(7)], axis=1)
    qds = np.stack([np.interp(ts, t0, qd[:, j]) for j in range(7)], axis=1)
    return TimedTrajectory(ts, qs, qds, binding=True)


def limit_violation(traj: TimedTrajectory, limits: ArmLimits, slack: float = LIMIT_SLACK) -> str | None:
    """A line naming the first velocity or acceleration (finite differences) above the limits
    times `slack`, or None: the independent check of a timed trajectory (a binding one against the
    skill's acceleration limit)."""
    over = np.abs(traj.qd_rad_s) > limits.velocity_rad_s * slack
    if np.any(over):
        k, j = np.argwhere(over)[0]
        return f"joint{j + 1} velocity {abs(traj.qd_rad_s[k, j]):.3f} rad/s at t = {traj.t_s[k]:.3f} s"
    if len(traj.t_s) > 2:
        qdd = np.diff(traj.qd_rad_s, axis=0) / np.diff(traj.t_s)[:, None]
        accel = limits.skill_acceleration_rad_s2 if traj.binding else limits.acceleration_rad_s2
        over = np.abs(qdd) > accel * slack
        if np.any(over):
            k, j = np.argwhere(over)[0]
            return f"joint{j + 1} acceleration {abs(qdd[k, j]):.2f} rad/s^2 at t = {traj.t_s[k]:.3f} s"
    return None


def _densify(path: np.ndarray) -> np.ndarray:
    """Drop repeated vertices and insert ones so that no joint moves more than DENSIFY_STEP_RAD."""
    keep = [path[0]]
    for q in path[1:]:
        if np.max(np.abs(q - keep[-1])) > 1e-9:
            keep.append(q)
    out = [keep[0]]
    for a, b in zip(keep[:-1], keep[1:]):
        n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / DENSIFY_STEP_RAD)))
        out.extend(a + (b - a) * (i / n) for i in range(1, n + 1))
    return np.array(out)


def _check_path(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 7 or len(q) == 0 or not np.all(np.isfinite(q)):
        raise MotionError(f"joint path: expected (N, 7) finite angles with N >= 1, got shape {q.shape}")
    return q
