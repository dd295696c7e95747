"""Energy terms of the optimizer: closed-form cases and finite-difference gradient checks."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from tests.grasp.helpers import can_object, can_side_region, wrap_pose
from zerodex.grasp.energy import (
    GAMMA,
    BatchedHand,
    GraspEnergy,
    ObjectSDF,
    affordance_loss,
    contact_distance,
    force_closure,
    limit_violation,
    penetration_depth,
    self_penetration,
    table_penetration,
)
from zerodex.grasp.hand_model import HandModel, command_from_normalized
from zerodex.grasp.optimize import apply_step
from zerodex.grasp.scene import GraspObject


@pytest.fixture(scope="module")
def hand() -> BatchedHand:
    return BatchedHand(HandModel.load())


@pytest.fixture(scope="module")
def box() -> GraspObject:
    return GraspObject.from_mesh("box", trimesh.creation.box((0.06, 0.06, 0.1)))


def _fd(f, x, eps=1e-6):
    """Central differences of a (B,)-valued f over every entry of x."""
    g = np.zeros_like(x)
    for idx in np.ndindex(x.shape[1:]):
        dx = np.zeros_like(x)
        dx[(slice(None), *idx)] = eps
        g[(slice(None), *idx)] = (f(x + dx) - f(x - dx)) / (2 * eps)
    return g


def test_forward_kinematics_equals_mujoco(hand):
    rng = np.random.default_rng(3)
    T = np.stack([wrap_pose(a, o) for a, o in zip(rng.uniform(0, 360, 4), rng.uniform(0, 0.03, 4))])
    q = np.stack([command_from_normalized(rng.random(6)) for _ in range(4)])
    xpos, xmat, _, _ = hand.forward(T, q)
    for i in range(4):
        d = hand.hand.set_pose(T[i], q[i])
        assert np.abs(d.xpos - xpos[i]).max() < 1e-9
        assert np.abs(d.xmat.reshape(-1, 3, 3) - xmat[i]).max() < 1e-9
    p, _ = hand.hand.points_world(T[0], q[0], hand.contact)
    assert np.abs(hand.points(xpos, xmat, hand.contact).p[0] - p).max() < 1e-9


def test_sdf_surface_inside_outside(box):
    sdf = ObjectSDF.build(box)
    pts = np.array([[0.03, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.01, 0.0], [0.05, 0.0, 0.0], [0.2, 0.0, 0.0]])
    d, g = sdf(pts)
    assert abs(d[0]) < 1e-9  # on the face
    assert d[1] == pytest.approx(-0.01, abs=1e-9)  # 1 cm inside the +x face
    assert d[2] == pytest.approx(-0.02, abs=1e-9)
    assert d[3] == pytest.approx(0.02, abs=1e-9)
    assert d[4] == pytest.approx(0.17, abs=1e-3)  # beyond the grid: clamped + the distance out
    assert np.allclose(g[3], [1, 0, 0], atol=1e-9)
    # the grid against its definition near the surface (within a cell's interpolation error)
    p = np.random.default_rng(0).uniform(-0.06, 0.06, (500, 3))
    exact = ObjectSDF.exact(box.hulls_obj, p)
    near = np.abs(exact) < 0.015
    assert np.abs(sdf(p[near])[0] - exact[near]).max() < 0.003


def test_sdf_gradient_matches_finite_differences():
    sdf = ObjectSDF.build(can_object())
    p = np.random.default_rng(1).uniform(-0.05, 0.05, (50, 3))
    _, g = sdf(p)
    num = np.stack([(sdf(p + e)[0] - sdf(p - e)[0]) / 2e-7 for e in np.eye(3) * 1e-7], axis=1)
    assert np.abs(num - g).max() < 1e-5


def test_contact_distance_zero_on_surface_and_gradient():
    E, g = contact_distance(np.zeros((1, 6)))
    assert E[0] == 0.0 and np.all(g == 0)
    d = np.random.default_rng(2).normal(0, 0.01, (3, 6))
    E, g = contact_distance(d)
    assert np.all(E > 0)
    assert np.allclose(_fd(lambda x: contact_distance(x)[0], d), g, atol=1e-6)


def test_force_closure_balanced_and_gradient():
    # two opposed pushes through the centre: no net force, no torque
    c = np.array([[[0.03, 0, 0], [-0.03, 0, 0]]])
    m = np.array([[[-1.0, 0, 0], [1.0, 0, 0]]])
    E, _, _ = force_closure(c, m, np.zeros(3), 0.05)
    assert E[0] == pytest.approx(0.0, abs=1e-12)
    # off-centre: a couple, positive
    E, _, _ = force_closure(c + [0, 0.02, 0] * np.array([[[1], [-1]]]), m, np.zeros(3), 0.05)
    assert E[0] > 0.1
    rng = np.random.default_rng(4)
    c, m = rng.normal(0, 0.03, (2, 6, 3)), rng.normal(0, 1, (2, 6, 3))
    E, gc, gm = force_closure(c, m, np.zeros(3), 0.05)
    assert np.allclose(_fd(lambda x: force_closure(x, m, np.zeros(3), 0.05)[0], c), gc, atol=1e-5)
    assert np.allclose(_fd(lambda x: force_closure(c, x, np.zeros(3), 0.05)[0], m), gm, atol=1e-5)


def test_affordance_loss_zero_on_region_and_hinge_margin():
    rp = np.array([[0.0, 0, 0], [0.1, 0, 0]])
    rn = np.array([[0.0, 0, 1], [0.0, 0, 1]])
    tree = cKDTree(rp)
    c = rp[None].copy()
    m = -rn[None].copy()  # the hand faces the region
    L_dist, L_dir, *_ = affordance_loss(c, m, tree, rp, rn)
    assert L_dist[0] == 0.0 and L_dir[0] == 0.0
    # the hinge: zero while 1 - alignment <= gamma, linear beyond
    for angle_deg, expect in ((30.0, 0.0), (60.0, 1 - GAMMA - np.cos(np.radians(60.0)))):
        a = np.radians(angle_deg)
        mt = np.array([[[np.sin(a), 0, -np.cos(a)]] * 2])
        _, L_dir, *_ = affordance_loss(c, mt, tree, rp, rn)
        assert L_dir[0] == pytest.approx(expect, abs=1e-12)
    # 1 cm off the region point: L_dist 1 cm for that contact, the mean over two
    L_dist, *_ = affordance_loss(c + np.array([[[0, 0, 0.01], [0, 0, 0]]]), m, tree, rp, rn)
    assert L_dist[0] == pytest.approx(0.005)
    rng = np.random.default_rng(5)
    c2 = rng.normal(0, 0.01, (2, 3, 3))
    m2 = rng.normal(0, 1, (2, 3, 3))
    _, _, gd, gm, _ = affordance_loss(c2, m2, tree, rp, rn)
    assert np.allclose(_fd(lambda x: affordance_loss(x, m2, tree, rp, rn)[0], c2), gd, atol=1e-6)
    assert np.allclose(_fd(lambda x: affordance_loss(c2, x, tree, rp, rn)[1], m2), gm, atol=1e-6)


def test_penetration_table_self_limits_closed_form():
    E, g = penetration_depth(np.array([[0.01, -0.002, -0.003]]))
    assert E[0] == pytest.approx(0.005) and np.all(g == [[0, -1, -1]])
    x = np.array([[[0, 0, 0.005], [0, 0, 0.5]]])
    E, g = table_penetration(x, np.array([0.01, 0.01]), 0.0)
    assert E[0] == pytest.approx(0.005) and g[0, 0, 2] == -1 and g[0, 1, 2] == 0
    pairs = np.array([[0, 1]])
    E, g = self_penetration(np.array([[[0, 0, 0], [0.015, 0, 0]]]), np.array([0.01, 0.01]), pairs)
    assert E[0] == pytest.approx(0.005) and g[0, 0, 0] == pytest.approx(1.0) and g[0, 1, 0] == pytest.approx(-1.0)
    E, _ = self_penetration(np.array([[[0, 0, 0], [0.05, 0, 0]]]), np.array([0.01, 0.01]), pairs)
    assert E[0] == 0.0
    lo, hi = np.zeros(6), np.ones(6)
    E, g = limit_violation(np.array([[-0.1, 0.5, 1.2, 0, 0, 0]]), lo, hi)
    assert E[0] == pytest.approx(0.3) and list(g[0, :3]) == [-1, 0, 1]


def test_hand_inside_object_penetrates_far_away_does_not(hand):
    can = can_object()
    p, n = can_side_region(can)
    energy = GraspEnergy(hand, can, p, n, table_z_obj=None)
    T_in = np.eye(4)  # the palm at the can's centre
    T_far = np.eye(4)
    T_far[:3, 3] = [0.5, 0.0, 0.0]
    q = command_from_normalized(np.full(6, 0.2))
    ev = energy(np.stack([T_in, T_far]), np.stack([q, q]), gradient=False)
    assert ev.terms["penetration"][0] > 0.05
    assert ev.terms["penetration"][1] == 0.0
    assert ev.terms["contact"][1] > 0.3  # every contact 40 cm or more from the can


def test_total_gradient_matches_finite_differences(hand):
    can = can_object()
    p, n = can_side_region(can)
    energy = GraspEnergy(hand, can, p, n, table_z_obj=-0.07)
    rng = np.random.default_rng(7)
    T = np.stack([wrap_pose(a, o) for a, o in zip(rng.uniform(0, 360, 4), rng.uniform(-0.005, 0.02, 4))])
    q = np.stack([command_from_normalized(rng.uniform(0.1, 0.7, 6)) for _ in range(4)])
    g = energy(T, q).gradient
    eps = 1e-6
    num = np.zeros_like(g)
    for k in range(12):
        dx = np.zeros((4, 12))
        dx[:, k] = eps
        num[:, k] = (energy(*apply_step(T, q, dx), gradient=False).total
                     - energy(*apply_step(T, q, -dx), gradient=False).total) / (2 * eps)
    # piecewise terms (the nearest region point, the selected contact, the hinges) may switch within
    # eps at a rare entry: compare robustly, every column and every candidate
    scale = np.abs(g).max(axis=1, keepdims=True)
    rel = np.abs(num - g) / scale
    assert np.median(rel) < 1e-6
    assert np.mean(rel < 1e-4) > 0.95
