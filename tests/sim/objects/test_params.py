"""Tests of category parameters: ranges, seeded sampling and validation messages."""

import dataclasses

import numpy as np
import pytest

from zerodex.sim.objects import (
    ObjectLibraryError,
    category_info,
    list_categories,
    param_ranges,
    sample_params,
)
from zerodex.sim.objects.params import validate_params


@pytest.mark.parametrize("category", list_categories())
def test_samples_lie_in_their_ranges_and_cover_them(category):
    ptype = category_info(category).params_type
    ranges = param_ranges(ptype)
    assert ranges, f"{category} declares no parameter ranges"
    rng = np.random.default_rng(7)
    draws = [sample_params(category, rng) for _ in range(40)]
    for name, rg in ranges.items():
        values = [getattr(p, name) for p in draws]
        if isinstance(rg[0], str):
            assert set(values) <= set(rg)
        else:
            lo, hi = rg
            assert all(lo <= v <= hi for v in values)
            assert np.ptp(values) > 0.5 * (hi - lo), f"{category}.{name} samples do not spread over the range"


def test_sampling_is_deterministic_for_a_seed():
    a = [sample_params("mug", np.random.default_rng(11)) for _ in range(2)]
    assert a[0] == a[1]
    assert a[0] != sample_params("mug", np.random.default_rng(12))


def test_mug_height_is_a_real_mug_height():
    lo, hi = param_ranges(category_info("mug").params_type)["height_m"]
    assert (lo, hi) == (0.09, 0.11)


def test_out_of_range_parameter_is_named_in_the_error():
    p = dataclasses.replace(category_info("mug").params_type(), height_m=0.5)
    with pytest.raises(ObjectLibraryError, match=r"mug: parameter height_m=0.5 is outside its range \[0.09, 0.11\]"):
        validate_params("mug", p)


def test_unknown_choice_is_named_in_the_error():
    p = dataclasses.replace(category_info("basket").params_type(), colour_name="green")
    with pytest.raises(ObjectLibraryError, match="colour_name='green' is not one of"):
        validate_params("basket", p)
