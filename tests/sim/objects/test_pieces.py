"""Tests of convex pieces: validation, exact lowest points, meshes and quaternion helpers."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zerodex.sim.objects import GeomPiece, ObjectLibraryError
from zerodex.sim.objects.pieces import (
    quat_wxyz_about_z,
    quat_wxyz_from_z_to,
    quat_wxyz_multiply,
    quat_wxyz_to_matrix,
)

RED = (1.0, 0.0, 0.0, 1.0)
unit = st.floats(-1.0, 1.0, allow_nan=False)


def _random_quat(rng):
    q = rng.normal(size=4)
    return tuple(q / np.linalg.norm(q))


@pytest.mark.parametrize(
    "kind,size",
    [("box", (0.03, 0.02, 0.01)), ("sphere", (0.02,)), ("capsule", (0.01, 0.04)),
     ("cylinder", (0.015, 0.03)), ("ellipsoid", (0.03, 0.02, 0.01))],
)
def test_lowest_z_matches_a_fine_mesh_for_any_pose(kind, size):
    rng = np.random.default_rng(3)
    for _ in range(5):
        piece = GeomPiece(kind, size, tuple(rng.uniform(-0.1, 0.1, 3)), _random_quat(rng), "body", RED)
        mesh_min = piece.mesh_obj().vertices[:, 2].min()
        # the mesh is inscribed in the true shape: its lowest vertex lies at or just above the exact one
        assert piece.lowest_z_obj() <= mesh_min + 1e-9
        assert mesh_min - piece.lowest_z_obj() < 0.03 * max(size)


def test_piece_meshes_are_watertight_in_the_object_frame():
    p = GeomPiece("capsule", (0.01, 0.05), (0.1, 0.2, 0.3), quat_wxyz_from_z_to((1, 0, 0)), "grasp", RED)
    m = p.mesh_obj()
    assert m.is_watertight
    assert np.allclose(m.bounds, [[0.1 - 0.06, 0.19, 0.29], [0.1 + 0.06, 0.21, 0.31]], atol=1e-3)


def test_mesh_piece_keeps_object_frame_vertices_read_only():
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], float)
    p = GeomPiece("mesh", (), (0.025, 0.025, 0.025), (1.0, 0.0, 0.0, 0.0), "body", RED, vertices_obj=v)
    assert np.allclose(p.lowest_z_obj(), 0.0)
    with pytest.raises(ValueError):
        p.vertices_obj[0, 0] = 1.0


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"kind": "cone", "size": (0.1,)}, "kind 'cone'"),
        ({"kind": "box", "size": (0.1, 0.1)}, "takes 3 size values"),
        ({"kind": "sphere", "size": (-0.1,)}, "sizes must be > 0"),
        ({"kind": "sphere", "size": (0.1,), "quat_obj_wxyz": (1.0, 1.0, 0.0, 0.0)}, "unit quaternion"),
        ({"kind": "mesh", "size": ()}, "needs vertices_obj"),
        ({"kind": "sphere", "size": (0.1,), "density_scale": 0.0}, "density_scale"),
    ],
)
def test_invalid_pieces_raise_with_the_field_named(kwargs, match):
    base = {"pos_obj": (0.0, 0.0, 0.0), "quat_obj_wxyz": (1.0, 0.0, 0.0, 0.0), "part": "body", "rgba": RED}
    base.update(kwargs)
    with pytest.raises(ObjectLibraryError, match=match):
        GeomPiece(**base)


@given(unit, unit, unit)
def test_quat_from_z_to_maps_z_onto_the_direction(x, y, z):
    d = np.array([x, y, z])
    if np.linalg.norm(d) < 1e-3:
        return
    R = quat_wxyz_to_matrix(quat_wxyz_from_z_to(d))
    assert np.allclose(R @ [0, 0, 1], d / np.linalg.norm(d), atol=1e-9)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)


def test_quat_multiply_composes_rotations_about_z():
    q = quat_wxyz_multiply(quat_wxyz_about_z(0.3), quat_wxyz_about_z(0.4))
    assert np.allclose(quat_wxyz_to_matrix(q), quat_wxyz_to_matrix(quat_wxyz_about_z(0.7)))
