"""Per-query random streams: reproducible from (seed, identity), independent across identities."""

import numpy as np
import pytest

from zerodex.sim.sim_vlm.rng import query_rng


def test_same_seed_and_identity_give_the_same_stream():
    a = query_rng(7, "view_points", "front", "step0_grasp").standard_normal(5)
    b = query_rng(7, "view_points", "front", "step0_grasp").standard_normal(5)
    np.testing.assert_array_equal(a, b)


def test_streams_differ_by_seed_and_by_every_identity_part():
    base = query_rng(7, "view_points", "front", "step0_grasp").standard_normal(3)
    for other in (
        query_rng(8, "view_points", "front", "step0_grasp"),
        query_rng(7, "view_points", "left", "step0_grasp"),
        query_rng(7, "view_points", "front", "step0_waypoint"),
        query_rng(7, "ray_vote", "front", "step0_grasp"),
    ):
        assert not np.allclose(base, other.standard_normal(3))


def test_identity_parts_are_joined_unambiguously():
    a = query_rng(0, "ab", "c").random()
    b = query_rng(0, "a", "bc").random()
    c = query_rng(0, 1).random()
    d = query_rng(0, "1").random()
    assert a != b and c != d


def test_stream_does_not_depend_on_what_was_drawn_before():
    first = query_rng(3, "x").random()
    for _ in range(10):
        query_rng(3, "y").random(100)
    assert query_rng(3, "x").random() == first


@pytest.mark.parametrize("seed", [-1, 1.5])
def test_bad_seed_is_refused(seed):
    with pytest.raises(ValueError, match="seed"):
        query_rng(seed, "x")
