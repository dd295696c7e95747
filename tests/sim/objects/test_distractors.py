"""Tests of the distractors: a hollow tape roll, a rolling marker, books and blocks at real sizes."""

import numpy as np

from zerodex.sim.objects import build_object, categories_in_group


def test_tape_roll_has_a_hole_through_it():
    t = build_object("tape_roll", "t", rng=np.random.default_rng(0))
    assert all(np.hypot(*p.vertices_obj[:, :2].T).min() >= t.params.inner_radius_m - 1e-9 for p in t.pieces)


def test_marker_rolls_and_book_lies_flat():
    m = build_object("marker", "m")
    assert m.condim == 6 and abs(m.rest_height_m) < 1e-9
    b = build_object("book", "b")
    assert np.ptp(b.bounds_obj(), axis=0)[2] <= 0.04 + 1e-9


def test_distractor_group_lists_them():
    assert {"book", "toy_block", "marker", "tape_roll"} <= set(categories_in_group("distractor"))
