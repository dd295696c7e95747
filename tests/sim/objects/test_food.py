"""Tests of the food: real sizes and masses, round fruit roll, the banana lies on its arc, food pieces are small and light."""

import numpy as np
import pytest

from zerodex.sim.objects import build_object


@pytest.mark.parametrize("category", ["apple", "orange"])
def test_round_fruit_are_fist_sized_and_roll(category):
    rng = np.random.default_rng(0)
    for _ in range(5):
        f = build_object(category, "f", rng=rng)
        d = np.ptp(f.bounds_obj(), axis=0)
        assert 0.07 <= d[0] <= 0.09 and 0.12 <= f.mass_kg <= 0.22
        assert f.condim == 6
        assert f.rest_height_m > 0.03


def test_banana_is_curved_and_every_segment_touches_the_table():
    b = build_object("banana", "b", rng=np.random.default_rng(3))
    segs = [p for p in b.pieces if p.kind == "capsule"]
    assert all(abs(p.lowest_z_obj()) < 1e-9 for p in segs)
    ys = [p.pos_obj[1] for p in segs]
    assert ys[0] > ys[2] and ys[-1] > ys[3]  # the ends curl towards +y
    assert 0.16 < np.ptp(b.bounds_obj()[:, 0]) < 0.23
    g = b.part_center_obj("grasp")
    assert abs(g[0]) < 0.02


def test_food_pieces_are_small_light_primitives_of_three_kinds():
    rng = np.random.default_rng(0)
    kinds = set()
    for _ in range(12):
        f = build_object("food_piece", "f", rng=rng)
        kinds.add(f.params.kind)
        d = np.ptp(f.bounds_obj(), axis=0)
        assert 0.005 <= d.min() and d.max() <= 0.022 + 1e-9 and 0.003 <= f.mass_kg <= 0.008
        assert all(p.kind != "mesh" for p in f.pieces) and f.piece_indices("grasp") == f.piece_indices("body")
        assert f.condim == (6 if f.params.kind == "ball" else 4)
    assert kinds == {"dice", "ball", "slice"}
