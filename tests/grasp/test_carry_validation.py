import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tests.grasp.helpers import can_object, wrap_pose
from zerodex.grasp.carry_validation import object_inertia, trajectory_wrenches_obj, validate_along_trajectory
from zerodex.grasp.closing import close_fingers
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import HandModel, command_from_normalized
from zerodex.grasp.scene import GraspScene

G = 9.81
DT = 0.01


def _poses(R, p):
    T = np.tile(np.eye(4), (len(p), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    return T


@given(st.floats(0.1, 3.0), st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3))
@settings(max_examples=25, deadline=None)
def test_an_object_at_rest_weighs_its_weight_in_its_own_frame(mass, euler):
    R = Rotation.from_euler("xyz", euler).as_matrix()
    T = _poses(np.repeat(R[None], 5, axis=0), np.zeros((5, 3)))
    w = trajectory_wrenches_obj(T, DT, mass, np.array([0.01, -0.02, 0.03]), np.diag([1e-3, 2e-3, 3e-3]))
    assert np.allclose(w[:, :3], R.T @ np.array([0.0, 0.0, -mass * G]))
    assert np.allclose(w[:, 3:], 0.0)


def test_a_linear_acceleration_adds_its_inertial_force():
    t = np.arange(50) * DT
    p = np.zeros((50, 3))
    p[:, 0] = 0.5 * 4.0 * t ** 2  # 4 m/s^2 along world x
    w = trajectory_wrenches_obj(_poses(np.repeat(np.eye(3)[None], 50, axis=0), p), DT, 2.0, np.zeros(3), np.eye(3) * 1e-3)
    assert np.allclose(w[2:-2, :3], [-8.0, 0.0, -2.0 * G], atol=1e-6)  # m (g - a)


def test_a_spin_about_a_fixed_axis_gives_the_centripetal_force_and_the_euler_torque():
    # the object turns about world z with angular acceleration 3 rad/s^2 from rest; its centre of
    # mass sits 0.1 m along object x, so it needs m (alpha x r + omega x (omega x r))
    alpha, mass, r = 3.0, 0.5, 0.1
    t = np.arange(40) * DT
    theta = 0.5 * alpha * t ** 2
    R = Rotation.from_euler("z", theta[:, None]).as_matrix()
    I = np.diag([1e-3, 2e-3, 4e-3])
    w = trajectory_wrenches_obj(_poses(R, np.zeros((40, 3))), DT, mass, np.array([r, 0.0, 0.0]), I)
    k = 20
    omega = alpha * t[k]
    # in the object frame the centre is at (r, 0, 0): centripetal along -x, tangential along +y
    expected_f = -mass * np.array([-omega ** 2 * r, alpha * r, 0.0]) + mass * np.array([0.0, 0.0, -G])
    assert np.allclose(w[k, :3], expected_f, atol=2e-3)
    assert np.allclose(w[k, 3:], [0.0, 0.0, -4e-3 * alpha], atol=1e-6)  # omega along a principal axis: no gyroscopic term


def test_the_gyroscopic_torque_of_a_steady_spin_off_a_principal_axis():
    omega = np.array([2.0, 0.0, 3.0])
    t = np.arange(30) * DT
    R = Rotation.from_rotvec(np.outer(t, omega)).as_matrix()
    I = np.diag([1e-3, 2e-3, 5e-3])
    w = trajectory_wrenches_obj(_poses(R, np.zeros((30, 3))), DT, 1.0, np.zeros(3), I)
    k = 15
    I_w = R[k] @ I @ R[k].T
    expected = -R[k].T @ np.cross(omega, I_w @ omega)
    assert np.allclose(w[k, 3:], expected, atol=1e-6)


def test_bad_trajectories_are_refused():
    with pytest.raises(GraspError, match="T_world_obj"):
        trajectory_wrenches_obj(np.eye(4), DT, 1.0, np.zeros(3), np.eye(3))
    with pytest.raises(GraspError, match="dt_s"):
        trajectory_wrenches_obj(np.eye(4)[None], 0.0, 1.0, np.zeros(3), np.eye(3))
    with pytest.raises(GraspError, match="mass_kg"):
        trajectory_wrenches_obj(np.eye(4)[None], DT, -1.0, np.zeros(3), np.eye(3))


@pytest.fixture(scope="module")
def scene():
    return GraspScene(can_object(), HandModel.load())


@pytest.fixture(scope="module")
def wrap(scene):
    T = wrap_pose(60.0, 0.01)
    closed = close_fingers(scene, T, command_from_normalized(np.array([0, 0, 0, 0, 0, 0.3])))
    return T, closed


def _lift(height_m, duration_s):
    """The object raised straight up by `height_m` with a smooth (cubic) profile."""
    t = np.linspace(0.0, 1.0, int(round(duration_s / DT)) + 1)
    p = np.zeros((len(t), 3))
    p[:, 2] = height_m * (3 * t ** 2 - 2 * t ** 3)
    return _poses(np.repeat(np.eye(3)[None], len(t), axis=0), p)


def test_a_wrap_holds_the_can_through_a_gentle_lift_and_not_through_a_violent_one(scene, wrap):
    T, closed = wrap
    com, inertia = object_inertia(scene)
    assert com.shape == (3,) and np.allclose(inertia, inertia.T) and np.all(np.linalg.eigvalsh(inertia) > 0)
    gentle = validate_along_trajectory(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, _lift(0.1, 1.0), DT)
    assert gentle.passed, gentle.reason
    assert gentle.peak_force_n == pytest.approx(1.5 * scene.mass_kg * (G + 0.6), rel=0.05)  # 6 h / T^2 = 0.6 m/s^2
    assert gentle.max_translation_m < 0.05 and gentle.duration_s == pytest.approx(1.0)
    # the same lift with forty times the load (a far heavier can, or a far faster lift) pulls it out
    violent = validate_along_trajectory(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, _lift(0.1, 1.0), DT,
                                        load_factor=60.0)
    assert not violent.passed and violent.reason.startswith("at ") and "s: " in violent.reason


def test_a_grasp_beside_the_object_fails_before_any_load(scene, wrap):
    T, closed = wrap
    beside = T.copy()
    beside[:3, 3] += 0.12 * T[:3, 1]
    r = validate_along_trajectory(scene, beside, closed.q_grasp_rad, closed.q_squeeze_rad, _lift(0.1, 0.5), DT)
    assert not r.passed and r.reason.startswith("touch:") and r.max_translation_m is None
    with pytest.raises(GraspError, match="load_factor"):
        validate_along_trajectory(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, _lift(0.1, 0.5), DT, load_factor=0)
