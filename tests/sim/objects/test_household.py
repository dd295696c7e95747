"""Tests of boxes: sizes within range, the label band never below the bottom."""

import numpy as np

from zerodex.sim.objects import build_object


def test_boxes_rest_on_their_bottom_with_sizes_in_range():
    rng = np.random.default_rng(0)
    for _ in range(6):
        b = build_object("box", "box", rng=rng)
        ext = np.ptp(b.bounds_obj(), axis=0)
        p = b.params
        assert np.allclose(ext, [p.length_m, p.width_m + 0.0016, p.height_m + 0.0008], atol=1e-6)
        assert b.rest_height_m == 0.0
        assert b.piece_indices("grasp") == (0,)
