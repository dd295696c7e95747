import numpy as np
import pytest

from tests.grasp.test_validation import scene, wrap  # noqa: F401 (the can's scene and wrap, module fixtures)
from zerodex.grasp.carry import CARRY_AXIS, CarryProtocol, carry_loads, validate_carry
from zerodex.grasp.errors import GraspError


def _poses(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.tile(np.eye(4), (len(R), 1, 1))
    T[:, :3, :3], T[:, :3, 3] = R, p
    return T


def _rot_z(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def test_at_rest_the_load_is_the_weight_in_the_object_frame():
    R = np.repeat(np.array([[[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]]), 5, axis=0)  # turned 90 deg about x
    f, t = carry_loads(_poses(R, np.zeros((5, 3))), 0.02, 2.0, np.array([0.1, 0.0, 0.0]), np.eye(3) * 0.01)
    # world gravity (0, 0, -9.81) seen from a frame whose y axis points up: along -y
    np.testing.assert_allclose(f, np.tile([0.0, -2.0 * 9.81, 0.0], (5, 1)), atol=1e-9)
    np.testing.assert_allclose(t, 0.0, atol=1e-9)


def test_a_constant_linear_acceleration_adds_minus_m_a():
    dt, a = 0.01, np.array([3.0, 0.0, 1.0])
    s = np.arange(40) * dt
    p = 0.5 * s[:, None] ** 2 * a
    f, _ = carry_loads(_poses(np.repeat(np.eye(3)[None], 40, axis=0), p), dt, 0.5, np.zeros(3), np.eye(3))
    np.testing.assert_allclose(f[2:-2], np.tile(0.5 * (np.array([0, 0, -9.81]) - a), (36, 1)), atol=1e-6)


def test_a_steady_spin_about_z_adds_the_centrifugal_force_and_no_torque():
    dt, w = 0.005, 4.0  # rad/s about the object's z, a principal axis
    ang = w * np.arange(60) * dt
    c = np.array([0.2, 0.0, 0.0])
    f, t = carry_loads(_poses(_rot_z(ang), np.zeros((60, 3))), dt, 1.0, c, np.diag([0.01, 0.02, 0.03]),
                       gravity_world=np.zeros(3))
    # the centre of mass circles the origin: it needs -m w^2 c towards the axis, the load is +m w^2 c
    np.testing.assert_allclose(f[2:-2], np.tile([w * w * 0.2, 0.0, 0.0], (56, 1)), atol=1e-6)
    np.testing.assert_allclose(t[2:-2], 0.0, atol=1e-6)


def test_an_angular_acceleration_needs_a_torque_about_the_centre_of_mass():
    dt, alpha = 0.005, 6.0
    s = np.arange(80) * dt
    f, t = carry_loads(_poses(_rot_z(0.5 * alpha * s ** 2), np.zeros((80, 3))), dt, 1.0, np.zeros(3),
                       np.diag([0.01, 0.02, 0.03]), gravity_world=np.zeros(3))
    np.testing.assert_allclose(t[3:-3, 2], -0.03 * alpha, rtol=1e-3)
    np.testing.assert_allclose(t[3:-3, :2], 0.0, atol=1e-6)


def test_loads_reject_bad_trajectories():
    with pytest.raises(GraspError, match="T_world_obj"):
        carry_loads(np.zeros((3, 3, 3)), 0.02, 1.0, np.zeros(3), np.eye(3))
    with pytest.raises(GraspError, match="dt_s"):
        carry_loads(np.tile(np.eye(4), (3, 1, 1)), 0.0, 1.0, np.zeros(3), np.eye(3))
    with pytest.raises(GraspError, match="non-finite"):
        bad = np.tile(np.eye(4), (3, 1, 1))
        bad[1, 0, 3] = np.nan
        carry_loads(bad, 0.02, 1.0, np.zeros(3), np.eye(3))


def test_protocol_rejects_non_positive_settings():
    with pytest.raises(GraspError, match="load_factor"):
        CarryProtocol(load_factor=0.0)
    with pytest.raises(GraspError, match="hold_s"):
        CarryProtocol(hold_s=-1.0)


def _lift_and_tilt(n: int = 50) -> np.ndarray:
    """A 1 s lift of 10 cm turning the object 60 degrees about x, at 50 Hz."""
    s = np.linspace(0.0, 1.0, n)
    a = np.radians(60.0) * s
    R = np.zeros((n, 3, 3))
    R[:, 0, 0] = 1.0
    R[:, 1, 1], R[:, 1, 2], R[:, 2, 1], R[:, 2, 2] = np.cos(a), -np.sin(a), np.sin(a), np.cos(a)
    p = np.zeros((n, 3))
    p[:, 2] = 0.1 * s
    return _poses(R, p)


def test_a_wrap_of_the_can_carries_it_through_a_lift_and_tilt(scene, wrap):
    T, closed = wrap
    r = validate_carry(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, _lift_and_tilt(), 0.02,
                       CarryProtocol(hold_s=0.1))
    assert r.passed, r.reason
    assert [a.axis for a in r.axes] == [CARRY_AXIS]
    assert r.axes[0].translation_m < 0.05 and r.axes[0].rotation_deg < 15.0
    assert r.force_n == pytest.approx(1.5 * scene.mass_kg * 9.81, rel=0.05)


def test_a_load_far_beyond_the_grip_fails_and_names_the_waypoint(scene, wrap):
    T, closed = wrap
    r = validate_carry(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, _lift_and_tilt(), 0.02,
                       CarryProtocol(load_factor=200.0, hold_s=0.1))
    assert not r.passed and r.reason.startswith(f"{CARRY_AXIS}:") and "at waypoint" in r.reason
    assert r.failed_axis == CARRY_AXIS


def test_a_grasp_beside_the_object_fails_for_lack_of_touch(scene, wrap):
    T, closed = wrap
    beside = T.copy()
    beside[:3, 3] += 0.12 * T[:3, 1]
    r = validate_carry(scene, beside, closed.q_grasp_rad, closed.q_squeeze_rad, _lift_and_tilt(), 0.02)
    assert not r.passed and r.reason.startswith("touch:") and r.axes == ()


def test_a_trajectory_longer_than_the_cap_is_refused(scene, wrap):
    T, closed = wrap
    with pytest.raises(GraspError, match="max_duration_s"):
        validate_carry(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, np.tile(np.eye(4), (100, 1, 1)), 0.02,
                       CarryProtocol(max_duration_s=1.0))
