"""Tests of the shape builders: walls of revolution without gaps, convex solids, arcs."""

import numpy as np
import pytest

from zerodex.sim.objects.shapes import (
    angle_within,
    arc_points,
    capsule_between,
    revolved_wall,
    solid_of_revolution,
)

GREY = (0.5, 0.5, 0.5, 1.0)


def test_revolved_wall_sectors_share_faces_and_close_the_ring():
    pieces = revolved_wall([(0.05, 0.0), (0.06, 0.05), (0.06, 0.1)], 0.004, 12, lambda a, k: "body", GREY)
    assert len(pieces) == 2 * 12
    ring = pieces[:12]
    for a, b in zip(ring, ring[1:] + ring[:1]):
        shared = {tuple(np.round(v, 12)) for v in a.vertices_obj} & {tuple(np.round(v, 12)) for v in b.vertices_obj}
        assert len(shared) == 4  # one full side face in common: no gap between neighbours
    r = np.hypot(pieces[0].vertices_obj[:, 0], pieces[0].vertices_obj[:, 1])
    assert np.isclose(r.max(), 0.06) and np.isclose(r.min(), 0.046)


def test_revolved_wall_names_parts_by_angle_and_ring():
    pieces = revolved_wall([(0.05, 0.0), (0.05, 0.05), (0.05, 0.1)], 0.004, 8,
                           lambda a, k: "grasp" if k == 1 and angle_within(a, 0.0, 0.5) else "body", GREY)
    grasp = [p for p in pieces if p.part == "grasp"]
    assert len(grasp) == 2 and all(p.pos_obj[0] > 0 and p.pos_obj[2] > 0.05 for p in grasp)


def test_wall_pieces_are_convex_solids():
    for p in revolved_wall([(0.05, 0.0), (0.07, 0.03)], 0.005, 10, lambda a, k: "body", GREY):
        m = p.mesh_obj()
        assert m.is_watertight and m.is_convex and m.volume > 0


def test_solid_of_revolution_is_round():
    p = solid_of_revolution([(0.0, 0.0), (0.05, 0.0), (0.04, 0.1), (0.0, 0.1)], 32, "body", GREY)
    v = p.vertices_obj
    assert np.allclose(np.hypot(v[:, 0], v[:, 1]).max(), 0.05)
    assert np.isclose(p.mesh_obj().volume, np.pi / 3 * 0.1 * (0.05**2 + 0.05 * 0.04 + 0.04**2), rtol=0.02)


def test_capsule_between_spans_its_end_points():
    p = capsule_between((0.0, 0.0, 0.0), (0.1, 0.0, 0.1), 0.01, "grasp", GREY)
    assert p.size == pytest.approx((0.01, np.sqrt(0.02) / 2))
    assert np.allclose(p.pos_obj, (0.05, 0.0, 0.05))
    assert p.lowest_z_obj() == pytest.approx(-0.01)


def test_arc_points_lie_on_the_circle():
    pts = arc_points((1.0, 0.0, 0.0), 0.5, (1, 0, 0), (0, 0, 1), 0.0, np.pi, 5)
    assert np.allclose([np.linalg.norm(p - [1.0, 0.0, 0.0]) for p in pts], 0.5)
    assert np.allclose(pts[0], [1.5, 0, 0]) and np.allclose(pts[-1], [0.5, 0, 0])


def test_angle_within_wraps_around_the_circle():
    assert angle_within(2 * np.pi - 0.1, 0.0, 0.2)
    assert not angle_within(np.pi, 0.0, 1.0)
