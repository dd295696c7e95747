"""Tests of the trash items: crumpled shapes rest on a stable face, real sizes and masses."""

import numpy as np
import pytest

from zerodex.sim.objects import build_object
from zerodex.sim.objects.categories.trash import stable_blob_vertices
from zerodex.sim.objects.shapes import lumpy_blob_vertices


@pytest.mark.parametrize("seed", range(6))
def test_stable_blob_rests_on_a_face_below_its_centre_of_mass(seed):
    rng = np.random.default_rng(seed)
    (v,) = stable_blob_vertices([lumpy_blob_vertices(rng, (0.03, 0.02, 0.015), (0, 0, 0), 30, 0.3)])
    zmin = v[:, 2].min()
    bottom = v[np.abs(v[:, 2] - zmin) < 1e-9]
    assert len(bottom) >= 3  # a face, not a vertex, on the table
    from scipy.spatial import Delaunay
    assert Delaunay(bottom[:, :2]).find_simplex([[0.0, 0.0]])[0] >= 0  # centre of mass over the face


@pytest.mark.parametrize("seed", range(3))
def test_crumpled_paper_is_random_per_seed_and_light(seed):
    a = build_object("crumpled_paper", "p", rng=np.random.default_rng(seed))
    b = build_object("crumpled_paper", "p", rng=np.random.default_rng(seed + 10))
    assert not np.array_equal(a.pieces[0].vertices_obj, b.pieces[0].vertices_obj)
    assert a.mass_kg < 0.01 and 0.02 < np.ptp(a.bounds_obj(), axis=0).max() < 0.08


def test_can_is_a_standard_drink_can():
    can = build_object("can", "can")
    ext = np.ptp(can.bounds_obj(), axis=0)
    assert 0.062 < ext[0] < 0.069 and 0.11 < ext[2] < 0.125
    assert can.condim == 6


def test_debris_pieces_are_small_enough_to_sweep():
    rng = np.random.default_rng(1)
    for _ in range(10):
        d = build_object("debris", "d", rng=rng)
        assert np.ptp(d.bounds_obj(), axis=0).max() <= 0.02
        assert d.mass_kg <= 0.004


def test_wrapper_is_thin_and_flat_underneath():
    w = build_object("wrapper", "w", rng=np.random.default_rng(2))
    assert w.bounds_obj()[1, 2] < 0.012
    assert all(p.lowest_z_obj() == 0.0 for p in w.pieces)
