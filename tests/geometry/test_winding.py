"""The winding-number inside test against closed-form shapes and trimesh's ray test."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.winding import points_inside_mesh, winding_numbers


def test_a_cube_winds_once_around_its_inside_and_not_around_its_outside():
    cube = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    points = np.array([[0.0, 0.0, 0.0], [0.9, -0.9, 0.5], [1.1, 0.0, 0.0], [0.0, 0.0, -3.0]])
    w = winding_numbers(cube.vertices, cube.faces, points)
    np.testing.assert_allclose(w, [1.0, 1.0, 0.0, 0.0], atol=1e-9)
    flipped = winding_numbers(cube.vertices, cube.faces[:, ::-1], points)  # inward-oriented faces
    np.testing.assert_allclose(flipped, [-1.0, -1.0, 0.0, 0.0], atol=1e-9)
    assert points_inside_mesh(cube.vertices, cube.faces[:, ::-1], points).tolist() == [True, True, False, False]


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_inside_an_icosphere_matches_the_radius_away_from_the_skin(x, y, z):
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    r = float(np.linalg.norm([x, y, z]))
    if abs(r - 1.0) < 0.02:  # the polyhedron's faces lie up to ~1 % inside the radius
        return
    assert points_inside_mesh(sphere.vertices, sphere.faces, np.array([[x, y, z]]))[0] == (r < 1.0)


def test_it_agrees_with_trimesh_and_gives_the_same_answer_every_time():
    mesh = trimesh.creation.annulus(r_min=0.02, r_max=0.04, height=0.05)  # a ring: not convex
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.05, 0.05, size=(3000, 3))
    ours = points_inside_mesh(mesh.vertices, mesh.faces, points)
    assert np.array_equal(ours, points_inside_mesh(mesh.vertices, mesh.faces, points))
    assert np.mean(ours == mesh.contains(points)) > 0.999
    assert 0.05 < ours.mean() < 0.6


def test_bad_input_is_a_geometry_error():
    cube = trimesh.creation.box()
    with pytest.raises(GeometryError, match="faces"):
        winding_numbers(cube.vertices, cube.faces + 100, np.zeros((1, 3)))
    with pytest.raises(GeometryError, match="finite"):
        winding_numbers(cube.vertices, cube.faces, np.array([[np.nan, 0.0, 0.0]]))
