"""Tests of the trash bin and baskets: rim and handle placement, cavity regions, colours."""

import numpy as np
import pytest

from zerodex.sim.objects import build_object
from zerodex.sim.objects.categories.containers import BASKET_COLOURS


@pytest.mark.parametrize("seed", range(4))
def test_bin_cavity_spans_from_floor_to_rim(seed):
    b = build_object("trash_bin", "bin", rng=np.random.default_rng(seed))
    r = b.region("opening")
    assert r.box_max_obj[2] == pytest.approx(b.params.height_m)
    assert r.box_min_obj[2] < 0.02
    assert b.fixed_by_default
    assert b.part_center_obj("grasp")[2] > 0.9 * b.params.height_m


@pytest.mark.parametrize("seed", range(4))
def test_basket_handles_stick_out_of_the_short_sides(seed):
    b = build_object("basket", "basket", rng=np.random.default_rng(seed))
    L = b.params.length_m
    assert b.part_center_obj("grasp")[0] > L / 2
    assert b.part_center_obj("handle_secondary")[0] < -L / 2
    assert b.part_center_obj("opening")[2] == pytest.approx(0.5 * (0.008 + b.params.height_m))


def test_basket_colour_follows_its_colour_name():
    for name, rgba in BASKET_COLOURS.items():
        p = build_object("basket", "b").params.__class__(colour_name=name)
        b = build_object("basket", "b", params=p)
        assert b.pieces[0].rgba == rgba and b.description == f"{name} basket"
    assert BASKET_COLOURS["blue"] != BASKET_COLOURS["red"]
