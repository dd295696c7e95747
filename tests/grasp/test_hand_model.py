import numpy as np
import pytest

from zerodex.geometry.se3 import T_from_R_t, quat_wxyz_to_matrix
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import (
    FINGER_NAMES,
    HAND_JOINT_NAMES,
    HandModel,
    clip_command,
    command_from_normalized,
    command_limits_rad,
    joint_angles_12,
)
from zerodex.robot import coupled_joint_angles, driver_ranges_rad


@pytest.fixture(scope="module")
def hand():
    return HandModel.load()


def _random_pose(rng):
    q = rng.normal(size=4)
    return T_from_R_t(quat_wxyz_to_matrix(q / np.linalg.norm(q)), rng.uniform(-0.2, 0.2, 3))


def test_joint_map_agrees_with_the_robot_linkage():
    rng = np.random.default_rng(100)
    lim = command_limits_rad()
    for _ in range(5):
        q6 = rng.uniform(lim[:, 0], lim[:, 1])
        by_name = coupled_joint_angles(q6)
        assert np.allclose(joint_angles_12(q6), [by_name[n] for n in HAND_JOINT_NAMES])


def test_command_limits_are_the_drivers_and_clip_holds_them():
    assert np.array_equal(command_limits_rad(), driver_ranges_rad())
    q = clip_command(np.array([-1.0, 2.0, 0.5, 0.5, 9.0, -3.0]))
    assert np.all(q >= command_limits_rad()[:, 0]) and np.all(q <= command_limits_rad()[:, 1])
    assert np.allclose(command_from_normalized(np.ones(6)), command_limits_rad()[:, 1])
    with pytest.raises(GraspError):
        joint_angles_12(np.zeros(5))


def test_palm_frame_axes_point_to_fingertips_little_finger_and_out_of_the_palm(hand):
    tips = hand.fingertips_world(np.eye(4), np.zeros(6))  # open hand, palm frame = world
    little, ring, middle, index, thumb = tips
    assert np.all(tips[:4, 0] > 0.08)  # +x: towards the fingertips
    assert little[1] > ring[1] > middle[1] > index[1]  # +y: towards the little finger
    assert thumb[2] > 0.0 and thumb[1] < index[1]  # thumb in front of the palm, on the index side
    closed = hand.fingertips_world(np.eye(4), command_from_normalized(np.array([1, 1, 1, 1, 0, 0])))
    assert np.all(closed[:4, 2] > tips[:4, 2] + 0.03)  # closing curls the fingers towards +z


def test_palm_pose_moves_every_point_rigidly(hand):
    rng = np.random.default_rng(101)
    q6 = command_from_normalized(rng.uniform(0, 1, 6))
    T = _random_pose(rng)
    p0, n0 = hand.points_world(np.eye(4), q6, hand.contact_points)
    p1, n1 = hand.points_world(T, q6, hand.contact_points)
    assert np.allclose(p1, p0 @ T[:3, :3].T + T[:3, 3], atol=1e-9)
    assert np.allclose(n1, n0 @ T[:3, :3].T, atol=1e-9)


def test_jacobians_match_finite_differences(hand):
    rng = np.random.default_rng(102)
    T = _random_pose(rng)
    q6 = command_from_normalized(rng.uniform(0.2, 0.8, 6))
    pts = hand.contact_points
    J = hand.point_jacobian(T, q6, pts)
    h = 1e-6
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        fd = (hand.points_world(T, q6 + dq, pts)[0] - hand.points_world(T, q6 - dq, pts)[0]) / (2 * h)
        assert np.allclose(J[:, :, 6 + k], fd, atol=1e-6), k
    for k in range(3):
        Tp, Tm = T.copy(), T.copy()
        Tp[k, 3] += h
        Tm[k, 3] -= h
        fd = (hand.points_world(Tp, q6, pts)[0] - hand.points_world(Tm, q6, pts)[0]) / (2 * h)
        assert np.allclose(J[:, :, k], fd, atol=1e-6)
        w = np.zeros(3)
        w[k] = h
        Rp = _rotvec(w) @ T[:3, :3]
        Rm = _rotvec(-w) @ T[:3, :3]
        fd = (hand.points_world(T_from_R_t(Rp, T[:3, 3]), q6, pts)[0]
              - hand.points_world(T_from_R_t(Rm, T[:3, 3]), q6, pts)[0]) / (2 * h)
        assert np.allclose(J[:, :, 3 + k], fd, atol=1e-6)
    # the coupled fingers: only a finger's own DoF moves its points
    little = np.array([f == "little" for f in pts.finger])
    assert np.allclose(J[little][:, :, 6 + 1:], 0.0)


def test_contact_points_lie_on_the_inner_surfaces(hand):
    pts = hand.contact_points
    assert set(pts.finger) == {"palm", *FINGER_NAMES}
    p, n = hand.points_world(np.eye(4), np.zeros(6), pts)  # open hand: inner sides face the palm's +z
    fingers = np.array([f in ("little", "ring", "middle", "index") for f in pts.finger])
    palm = np.array([f == "palm" for f in pts.finger])
    assert np.all(n[palm, 2] > 0.79) and np.all(np.abs(p[palm, 2]) < 0.007)
    assert np.mean(n[fingers, 2]) > 0.5
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)


def test_sphere_proxy_covers_every_collision_mesh_vertex(hand):
    proxy = hand.proxy
    for body, mesh in hand.link_meshes.items():
        mine = proxy.body_ids == body
        d = np.linalg.norm(np.asarray(mesh.vertices)[:, None] - proxy.centers_body[mine][None], axis=2)
        assert np.all(np.min(d - proxy.radii_m[mine][None], axis=1) <= 1e-9)
    assert proxy.radii_m.max() < 0.04


def _rotvec(w):
    th = np.linalg.norm(w)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
