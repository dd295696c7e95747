import math

import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import (
    XARM7_ACCELERATION_LIMIT_RAD_S2,
    XARM7_SKILL_ACCELERATION_LIMIT_RAD_S2,
    XARM7_VELOCITY_LIMIT_RAD_S,
    ArmLimits,
)
from zerodex.motion.timing import CONTROL_RATE_HZ, TimedTrajectory, limit_violation, time_binding, time_free_path

LIMITS = ArmLimits(
    lower_rad=np.full(7, -6.0), upper_rad=np.full(7, 6.0),
    velocity_rad_s=np.array(XARM7_VELOCITY_LIMIT_RAD_S), acceleration_rad_s2=np.array(XARM7_ACCELERATION_LIMIT_RAD_S2),
)


def test_free_path_is_timed_within_the_limits_at_the_control_rate():
    path = np.zeros((3, 7))
    path[1, 0] = 1.5
    path[2, :2] = (1.5, -1.0)
    traj = time_free_path(path, LIMITS)
    assert limit_violation(traj, LIMITS) is None
    assert np.allclose(traj.q_rad[0], path[0]) and np.allclose(traj.q_rad[-1], path[-1])
    assert np.allclose(traj.qd_rad_s[[0, -1]], 0.0)
    steps = np.diff(traj.t_s)
    assert np.allclose(steps[:-1], 1.0 / CONTROL_RATE_HZ) and steps[-1] <= 1.0 / CONTROL_RATE_HZ + 1e-12
    # Not slower than needed: a 1.5 rad move at 10 rad/s^2 and pi rad/s takes at least 2 sqrt(1.5/10) s.
    assert traj.duration_s >= 2 * math.sqrt(1.5 / 10.0) - 1e-6
    assert traj.duration_s < 5.0
    # The timed samples stay near the checked polyline (toppra's spline through dense vertices).
    d = np.min(np.linalg.norm(traj.q_rad[:, None, :2] - _polyline(path[:, :2])[None], axis=2), axis=1)
    assert d.max() < 0.01


def test_a_transit_along_a_joint_limit_is_timed_without_crossing_it():
    # joint 2 at its upper limit for two waypoints: toppra's spline overshoots it by up to 5 mrad
    # between them, and the executor refuses such a sample (a slide's return, throw_away_trash seed 16);
    # the transits are clipped, the tracked segments checked by the planner (their overshoot rejects a grasp)
    limits = ArmLimits(lower_rad=np.array([-6.28, -2.059, -6.28, -0.19198, -6.28, -1.69297, -6.28]),
                       upper_rad=np.array([6.28, 2.0944, 6.28, 3.927, 6.28, 3.14159, 6.28]),
                       velocity_rad_s=LIMITS.velocity_rad_s, acceleration_rad_s2=LIMITS.acceleration_rad_s2)
    overshoot = 0.0
    for trial in range(30):
        rng = np.random.default_rng(trial)
        n = int(rng.integers(3, 12))
        path = rng.uniform(limits.lower_rad * 0.3, limits.upper_rad * 0.3, size=(n, 7))
        k = int(rng.integers(1, n - 1))
        path[k:k + 2, 1] = limits.upper_rad[1]
        path[k - 1, 1] = limits.upper_rad[1] - rng.uniform(0.0, 0.5)
        traj = time_free_path(path, limits, clip_to_limits=True)
        assert np.all(traj.q_rad <= limits.upper_rad) and np.all(traj.q_rad >= limits.lower_rad)
        assert np.allclose(traj.q_rad[[0, -1]], path[[0, -1]])
        overshoot = max(overshoot, float((time_free_path(path, limits).q_rad - limits.upper_rad).max()))
    assert overshoot > 1e-4  # unclipped, the spline does cross it


def test_a_single_configuration_gives_one_sample():
    traj = time_free_path(np.zeros((2, 7)), LIMITS)
    assert traj.q_rad.shape == (1, 7)


def test_binding_segment_keeps_its_timing_or_is_too_fast():
    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros((11, 7))
    q[:, 2] = 0.5 * np.sin(np.pi * t)  # peak 1.57 rad/s: within pi rad/s; accel 4.9 rad/s^2
    traj = time_binding(t, q, LIMITS)
    assert not isinstance(traj, Infeasible) and traj.binding
    assert traj.duration_s == pytest.approx(1.0) and len(traj.t_s) == 101
    fast = time_binding(t * 0.2, q, LIMITS)  # the same motion in 0.2 s: 7.9 rad/s
    assert isinstance(fast, Infeasible) and fast.reason == "too_fast" and fast.waypoint == 0


def test_a_skill_may_use_the_sdk_acceleration_cap_but_free_segments_may_not():
    skill_limits = ArmLimits(LIMITS.lower_rad, LIMITS.upper_rad, LIMITS.velocity_rad_s, LIMITS.acceleration_rad_s2,
                             skill_acceleration_rad_s2=np.array(XARM7_SKILL_ACCELERATION_LIMIT_RAD_S2))
    t = np.linspace(0.0, 0.5, 51)
    q = np.zeros((51, 7))
    q[:, 1] = 0.3 * (1 - np.cos(2 * np.pi * t / 0.5))  # peak accel 0.3 (2 pi / 0.5)^2 = 47 -> too much
    q[:, 1] *= 15.0 / 47.4  # peak 15 rad/s^2: over the free limit, under the skill's
    assert isinstance(time_binding(t, q, LIMITS), Infeasible)
    traj = time_binding(t, q, skill_limits)
    assert not isinstance(traj, Infeasible)
    assert limit_violation(traj, skill_limits) is None
    free_view = TimedTrajectory(traj.t_s, traj.q_rad, traj.qd_rad_s)  # the same samples, not binding
    assert "acceleration" in (limit_violation(free_view, skill_limits) or "")
    with pytest.raises(MotionError):
        ArmLimits(LIMITS.lower_rad, LIMITS.upper_rad, LIMITS.velocity_rad_s, LIMITS.acceleration_rad_s2,
                  skill_acceleration_rad_s2=np.full(7, 5.0))


def test_limit_violation_names_the_joint():
    t = np.array([0.0, 0.01, 0.02])
    qd = np.zeros((3, 7))
    qd[1, 4] = 4.0
    from zerodex.motion.timing import TimedTrajectory

    line = limit_violation(TimedTrajectory(t, np.zeros((3, 7)), qd), LIMITS)
    assert line is not None and line.startswith("joint5 velocity")


def test_bad_paths_raise():
    with pytest.raises(MotionError, match=r"\(N, 7\)"):
        time_free_path(np.zeros((3, 6)), LIMITS)


def _polyline(pts: np.ndarray, n: int = 400) -> np.ndarray:
    out = [a + (b - a) * s for a, b in zip(pts[:-1], pts[1:]) for s in np.linspace(0, 1, n)]
    return np.array(out)
