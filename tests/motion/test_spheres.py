"""The sphere model: URDF forward kinematics against MuJoCo's link poses, closed-form distances
to boxes, cylinders and spheres, and the batched checker against direct sphere arithmetic."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.spheres import (Obstacles, SphereChecker, UrdfChain, box_distance, cylinder_distance,
                                    fit_spheres, sphere_distance, urdf_spheres)

JOINTS = ["j1", "j2", "j3", "j4"]

URDF = """<?xml version="1.0"?>
<robot name="toy">
  <link name="base"/>
  <link name="a"><collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="b"><collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
                 <collision><origin xyz="0.2 0 0"/><geometry><sphere radius="0.04"/></geometry></collision></link>
  <link name="mount"/>
  <link name="c"><collision><origin xyz="0 0.1 0"/><geometry><sphere radius="0.03"/></geometry></collision></link>
  <link name="d"><collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.03"/></geometry></collision></link>
  <link name="tip"><collision><origin xyz="0 0 0.02"/><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.2" rpy="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.2" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2"/></joint>
  <joint name="fix" type="fixed"><parent link="b"/><child link="mount"/><origin xyz="0.3 0 0" rpy="0.2 0.1 -0.4"/></joint>
  <joint name="j3" type="revolute"><parent link="mount"/><child link="c"/><origin xyz="0 0 0.05"/>
    <axis xyz="0.6 0 0.8"/><limit lower="-2.5" upper="2.5"/></joint>
  <joint name="j4" type="revolute"><parent link="c"/><child link="d"/><origin xyz="0 0.2 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 -1"/><limit lower="-2" upper="2"/></joint>
  <joint name="tipfix" type="fixed"><parent link="d"/><child link="tip"/><origin xyz="0 0 0.1" rpy="0 0.5 0"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def urdf(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spheres") / "toy.urdf"
    path.write_text(URDF)
    return path


def mujoco_model(urdf: Path):
    text = urdf.read_text().replace("<robot name=\"toy\">", '<robot name="toy"><mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>')
    spec = mujoco.MjSpec.from_string(text)
    model = spec.compile()
    return model, mujoco.MjData(model)


def test_forward_kinematics_matches_mujoco_at_random_configurations(urdf):
    chain = UrdfChain.from_urdf(urdf, JOINTS)
    model, data = mujoco_model(urdf)
    names = ["a", "b", "mount", "c", "d", "tip"]
    rng = np.random.default_rng(0)
    q = rng.uniform(chain.lower_rad, chain.upper_rad, (25, 4))
    R, p = chain.link_poses(q, names)
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in JOINTS]
    for b in range(len(q)):
        data.qpos[adr] = q[b]
        mujoco.mj_kinematics(model, data)
        for k, name in enumerate(names):
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            assert np.allclose(p[b, k], data.xpos[body], atol=1e-9), name
            assert np.allclose(R[b, k], data.xmat[body].reshape(3, 3), atol=1e-9), name
    assert np.allclose(chain.lower_rad, [-3, -2, -2.5, -2]) and np.allclose(chain.upper_rad, [3, 2, 2.5, 2])


def test_unknown_joint_is_refused(urdf):
    with pytest.raises(MotionError, match="no revolute joints"):
        UrdfChain.from_urdf(urdf, ["j1", "nope"])


def test_box_cylinder_sphere_distances_match_closed_form():
    R = np.eye(3)
    c = np.zeros((1, 3))
    half = np.array([[0.1, 0.2, 0.3]])
    pts = np.array([[0.5, 0, 0], [0.2, 0.3, 0], [0.2, 0.3, 0.5], [0.05, 0, 0], [0, 0.19, 0.1]])
    want = [0.4, np.hypot(0.1, 0.1), np.linalg.norm([0.1, 0.1, 0.2]), -0.05, -0.01]
    assert np.allclose(box_distance(pts, c, R[None], half)[:, 0], want)
    # A box turned 90 deg about z swaps its x and y extents.
    Rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    assert box_distance(np.array([[0.5, 0, 0]]), c, Rz[None], half)[0, 0] == pytest.approx(0.3)
    # Cylinder radius 0.1, half height 0.2, axis z; then one lying along x.
    cyl = np.array([[0.3, 0, 0], [0.1, 0.1, 0.3], [0, 0, 0.5], [0.05, 0, 0.1]])
    want = [0.2, np.hypot(np.hypot(0.1, 0.1) - 0.1, 0.1), 0.3, -0.05]
    assert np.allclose(cylinder_distance(cyl, c, R[None], np.array([0.1]), np.array([0.2]))[:, 0], want)
    Ry = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]])  # local z along world x
    assert cylinder_distance(np.array([[0.5, 0, 0]]), c, Ry[None], np.array([0.1]), np.array([0.2]))[0, 0] == pytest.approx(0.3)
    assert sphere_distance(np.array([[0, 0, 1.0]]), c, np.array([0.25]))[0, 0] == pytest.approx(0.75)


def test_box_distance_agrees_with_sampled_surface():
    rng = np.random.default_rng(1)
    ang = 0.7
    R = np.array([[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
    center, half = np.array([0.2, -0.1, 0.3]), np.array([0.1, 0.05, 0.2])
    # Dense samples of the box's surface in the world.
    u = rng.uniform(-1, 1, (60000, 3))
    face = rng.integers(0, 3, len(u))
    u[np.arange(len(u)), face] = np.sign(u[np.arange(len(u)), face])
    surf = (u * half) @ R.T + center
    pts = rng.uniform(-0.3, 0.7, (40, 3))
    got = box_distance(pts, center[None], R[None], half[None])[:, 0]
    outside = got > 0
    brute = np.min(np.linalg.norm(pts[:, None] - surf, axis=-1), axis=1)
    assert np.allclose(got[outside], brute[outside], atol=3e-3)


def test_checker_matches_direct_sphere_arithmetic(urdf):
    chain = UrdfChain.from_urdf(urdf, JOINTS)
    spheres = urdf_spheres(urdf)
    assert sorted(spheres) == ["a", "b", "c", "d", "tip"] and len(spheres["b"]) == 2
    obstacles = Obstacles(box_center=np.array([[0.3, 0.0, 0.4]]), box_R=np.eye(3)[None], box_half=np.array([[0.05, 0.3, 0.05]]),
                          cyl_center=np.array([[-0.3, 0.1, 0.3]]), cyl_R=np.eye(3)[None], cyl_radius=np.array([0.05]),
                          cyl_half_height=np.array([0.3]), sph_center=np.array([[0.0, 0.35, 0.35]]), sph_radius=np.array([0.08]))
    margin = 0.01
    checker = SphereChecker(chain, spheres, obstacles, margin, self_pairs=[("a", "d"), ("a", "tip")])
    rng = np.random.default_rng(2)
    q = rng.uniform(chain.lower_rad, chain.upper_rad, (400, 4))
    got = checker.valid(q)
    # Direct: every sphere's world centre, its distance to each obstacle, the two self pairs.
    names = list(spheres)
    R, p = chain.link_poses(q, names)
    want = np.ones(len(q), dtype=bool)
    centres = {}
    for k, name in enumerate(names):
        centres[name] = [(p[:, k] + np.einsum("bij,j->bi", R[:, k], c), r) for c, r in spheres[name]]
        for w, r in centres[name]:
            want &= np.all(obstacles.signed_distance(w) >= r + margin, axis=1)
    for a, b in (("a", "d"), ("a", "tip")):
        for wa, ra in centres[a]:
            for wb, rb in centres[b]:
                want &= np.linalg.norm(wa - wb, axis=1) >= ra + rb
    assert 0.2 < want.mean() < 0.95  # both verdicts occur
    assert np.array_equal(got, want)
    # Outside the joint limits is invalid whatever the geometry.
    assert not checker.valid(np.array([[3.5, 0, 0, 0]]))[0]
    assert checker.count == 401


def test_fitted_spheres_cover_the_surface_points():
    rng = np.random.default_rng(3)
    surface = rng.normal(size=(500, 3))
    surface /= np.linalg.norm(surface, axis=1, keepdims=True)
    surface *= [0.2, 0.05, 0.05]  # an ellipsoid's surface
    interior = rng.uniform(-1, 1, (3000, 3)) * [0.2, 0.05, 0.05]
    interior = interior[np.sum((interior / [0.2, 0.05, 0.05]) ** 2, axis=1) < 1]
    centres, radii = fit_spheres(surface, interior, 6, rng)
    gap = np.min(np.linalg.norm(surface[:, None] - centres, axis=-1) - radii, axis=1)
    assert np.all(gap <= 1e-12) and len(radii) <= 6 and radii.max() < 0.2
