"""Tests of the kitchen categories: where the handle, spout, opening and support parts are."""

import numpy as np
import pytest

from zerodex.sim.objects import build_object

SEEDS = range(4)


def _build(category, seed):
    return build_object(category, f"{category}_0", rng=np.random.default_rng(seed))


@pytest.mark.parametrize("seed", SEEDS)
def test_mug_grasp_centre_is_on_the_handle_side_far_from_the_axis(seed):
    mug = _build("mug", seed)
    g = mug.part_center_obj("grasp")
    assert g[0] > mug.params.radius_m + 0.005
    assert abs(g[1]) < 1e-6
    assert 0.3 * mug.params.height_m < g[2] < 0.7 * mug.params.height_m
    assert 0.09 <= mug.bounds_obj()[1, 2] <= 0.11


@pytest.mark.parametrize("seed", SEEDS)
def test_mug_handle_leaves_room_for_fingers(seed):
    mug = _build("mug", seed)
    p = mug.params
    gap = p.handle_reach_m - p.handle_tube_radius_m - 0.5 * p.wall_m
    assert gap >= 0.02
    assert 0.02 <= 2 * p.handle_tube_radius_m <= 0.024


@pytest.mark.parametrize("seed", SEEDS)
def test_kettle_spout_tip_is_out_front_and_up_and_the_grip_behind(seed):
    k = _build("kettle", seed)
    tip, grip = k.part_center_obj("functional_tip"), k.part_center_obj("grasp")
    assert tip[0] > k.params.base_radius_m and tip[2] > 0.4 * k.params.height_m
    assert grip[0] < -k.params.base_radius_m - 0.03
    assert 0.022 <= 2 * k.params.grip_radius_m <= 0.03


@pytest.mark.parametrize("seed", SEEDS)
def test_pot_and_pan_handles_point_to_plus_x(seed):
    pot, pan = _build("pot", seed), _build("pan", seed)
    assert pot.part_center_obj("grasp")[0] > pot.params.radius_m
    assert pot.part_center_obj("handle_secondary")[0] < -pot.params.radius_m
    assert pan.part_center_obj("grasp")[0] > pan.params.radius_m + 0.05
    assert 0.02 <= 2 * pot.params.handle_tube_radius_m <= 0.024
    assert 0.022 <= 2 * pan.params.handle_radius_m <= 0.03


@pytest.mark.parametrize("seed", SEEDS)
def test_stove_support_is_on_top_of_the_first_burner(seed):
    stove = _build("stove", seed)
    s = stove.part_center_obj("support")
    burner = stove.part_mesh_obj("support").bounds
    assert burner[0, 0] < s[0] < burner[1, 0] and burner[0, 1] < s[1] < burner[1, 1]
    assert s[2] == pytest.approx(burner[1, 2], abs=1e-6)
    assert stove.fixed_by_default


@pytest.mark.parametrize("seed", SEEDS)
def test_plate_support_is_the_top_of_its_base_and_the_grasp_is_the_rim(seed):
    plate = _build("plate", seed)
    s = plate.part_center_obj("support")
    assert np.allclose(s[:2], 0.0) and s[2] == pytest.approx(plate.params.thickness_m)
    g = plate.part_center_obj("grasp")
    assert g[0] > plate.params.base_ratio * plate.params.radius_m


@pytest.mark.parametrize("category", ["bowl", "cup"])
def test_vessel_grasp_is_a_side_of_the_wall(category):
    obj = _build(category, 1)
    g = obj.part_center_obj("grasp")
    r_top = obj.bounds_obj()[1, 0]
    assert 0.6 * r_top < g[0] <= r_top and abs(g[1]) < 1e-6


def test_wok_style_gives_a_deeper_curved_pan():
    rng = np.random.default_rng(0)
    woks = [o for o in (build_object("pan", "p", rng=rng) for _ in range(12)) if o.description == "wok"]
    pans = [o for o in (build_object("pan", "p", rng=np.random.default_rng(s)) for s in range(12)) if o.description == "frying pan"]
    assert woks and pans
    assert woks[0].bounds_obj()[1, 2] > woks[0].params.height_m * 1.2


@pytest.mark.parametrize("seed", SEEDS)
def test_bottle_cap_is_on_top(seed):
    b = _build("bottle", seed)
    assert b.part_center_obj("functional_tip")[2] > 0.9 * b.params.height_m
    assert b.condim == 6


@pytest.mark.parametrize("seed", SEEDS)
def test_wok_is_wide_and_shallow_with_a_long_handle_and_its_tip_at_the_base_centre(seed):
    w = _build("wok", seed)
    p = w.params
    grip, tip = w.part_center_obj("grasp"), w.part_center_obj("functional_tip")
    assert 2 * p.rim_radius_m > 3 * p.depth_m  # wide and shallow
    assert grip[0] > p.rim_radius_m + 0.05 and grip[2] > p.depth_m * 0.8  # the handle reaches out from the rim
    assert 0.024 <= 2 * p.handle_radius_m <= 0.028
    assert np.allclose(tip[:2], 0.0, atol=1e-9) and tip[2] < 0.005  # the centre of the base
    region = w.region("opening")
    assert region.contains_obj([[0.0, 0.0, 0.01], [0.6 * p.rim_radius_m, 0.0, p.depth_m - 0.005]]).all()
    assert not region.contains_obj([[0.0, 0.0, p.depth_m + 0.01]])[0]
    from zerodex.sim.objects import inertia_of

    com, _, _ = inertia_of(w)
    assert abs(com[0]) < 0.6 * p.base_ratio * p.rim_radius_m  # stands on its base, handle and all
