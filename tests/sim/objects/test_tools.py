"""Tests of the tools: handles thick enough to grasp, functional tips where the tool acts."""

import numpy as np
import pytest

from zerodex.sim.objects import build_object

SEEDS = range(4)


def _build(category, seed):
    return build_object(category, f"{category}_0", rng=np.random.default_rng(seed))


@pytest.mark.parametrize("seed", SEEDS)
def test_broom_tip_is_at_the_bristle_end_far_from_the_handle(seed):
    b = _build("broom", seed)
    tip, grip = b.part_center_obj("functional_tip"), b.part_center_obj("grasp")
    assert tip[2] < b.part_center_obj("body")[2] and tip[2] < b.params.bristle_length_m
    assert grip[0] - tip[0] > 0.1
    assert b.part_mesh_obj("functional_tip").bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    assert 0.022 <= 2 * b.params.handle_radius_m <= 0.03
    assert grip[2] > 0.04  # the handle is off the table, fingers fit under it


@pytest.mark.parametrize("seed", SEEDS)
def test_hammer_tip_is_the_striking_face_of_the_head(seed):
    h = _build("hammer", seed)
    tip, grip = h.part_center_obj("functional_tip"), h.part_center_obj("grasp")
    assert abs(tip[0]) < 0.02 and tip[1] > 0.3 * h.params.head_length_m
    assert grip[0] > 0.5 * h.params.handle_length_m
    assert 0.024 <= 2 * h.params.handle_radius_m <= 0.03


@pytest.mark.parametrize("seed", SEEDS)
def test_knife_edge_runs_along_minus_y_of_the_blade(seed):
    k = _build("knife", seed)
    edge, spine = k.part_center_obj("functional_tip"), k.part_center_obj("body")
    assert edge[0] < 0 and spine[0] < 0 and k.part_center_obj("grasp")[0] > 0
    assert edge[1] < spine[1]


@pytest.mark.parametrize("seed", SEEDS)
def test_dustpan_lip_is_at_the_front_and_handle_at_the_back(seed):
    d = _build("dustpan", seed)
    lip, grip = d.part_center_obj("functional_tip"), d.part_center_obj("grasp")
    assert lip[0] < -d.params.depth_m / 2 + 0.001 and lip[2] < 0.005
    assert grip[0] > d.params.depth_m / 2


def test_peg_fits_the_peg_board_hole():
    rng = np.random.default_rng(0)
    for _ in range(10):
        peg, board = build_object("peg", "peg", rng=rng), build_object("peg_board", "board", rng=rng)
        assert peg.params.radius_m + 0.001 < board.params.hole_half_m
        r = board.region("opening")
        assert r.box_max_obj[0] == pytest.approx(board.params.hole_half_m)


def test_sponge_scrub_pad_is_on_top_and_the_foam_is_the_grasp():
    s = _build("sponge", 0)
    assert s.part_center_obj("functional_tip")[2] > s.params.foam_height_m
    assert s.piece_indices("grasp") == s.piece_indices("body")
    assert s.friction[0] > 1.0
