"""The pinch template on a thin box lying on a table: from above, the fingertips may touch the table,
the palm and proximal links keep the clearance, and the thumb with two fingers touch the box."""

import numpy as np
import pytest
import trimesh

from zerodex.grasp.closing import limit_squeeze_on_support
from zerodex.grasp.errors import GraspError
from zerodex.grasp.scene import GraspObject, GraspScene
from zerodex.grasp.support import DEFAULT_SUPPORT_CLEARANCE_M, SupportPlane
from zerodex.grasp.pinch import NEAR_M, PinchSettings, footprint_axes, is_low_region, pinch_centres, sample_pinch_grasps
from tests.grasp.helpers import CAN_HEIGHT_M, can_object, can_side_region

BOX_M = (0.11, 0.055, 0.008)  # a wrapper-sized slab, 8 mm thick


def _slab(extents=BOX_M) -> tuple[GraspObject, SupportPlane, np.ndarray, np.ndarray]:
    obj = GraspObject.from_mesh("slab", trimesh.creation.box(extents=extents))
    p, n = obj.surface_points(2000, seed=0)
    return obj, SupportPlane([0.0, 0.0, 1.0], -extents[2] / 2), p, n  # the table under the slab's bottom face


def test_a_thin_slab_is_low_and_a_standing_can_is_not():
    _, table, p, _ = _slab()
    assert is_low_region(p, table)
    can = can_object()
    cp, _ = can_side_region(can)
    assert not is_low_region(cp, SupportPlane([0.0, 0.0, 1.0], -CAN_HEIGHT_M / 2))
    assert not is_low_region(p, None)
    long, narrow = footprint_axes(p, table)
    assert abs(long[0]) == pytest.approx(1.0, abs=1e-3) and abs(narrow[1]) == pytest.approx(1.0, abs=1e-3)


def test_the_narrow_axis_of_uneven_points_is_the_thinnest_direction_not_a_diagonal():
    # a wrapper's footprint (11.6 x 6.2 cm) known by its corners and by points crowded at two
    # opposite corners, as a coarse mesh's region vertices can be: their principal axes lie 18
    # degrees off the length, the thinnest direction of their outline is the width
    rng = np.random.default_rng(4)
    L, W = 0.116, 0.062
    corners = np.array([(sx * L / 2, sy * W / 2, z) for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, 0.005)])
    near_a = np.array([-L / 2, -W / 2, 0.0]) + rng.uniform(0, 0.015, (10, 3)) * [1, 1, 0.3]
    near_b = np.array([L / 2, W / 2, 0.0]) - rng.uniform(0, 0.015, (10, 3)) * [1, 1, -0.3]
    pts = np.concatenate([corners, near_a, near_b])
    centred = pts[:, :2] - pts[:, :2].mean(axis=0)
    principal = np.linalg.eigh(centred.T @ centred)[1][:, 1]
    assert abs(principal[0]) < 0.97  # the principal axis is off the length
    long, narrow = footprint_axes(pts, SupportPlane([0.0, 0.0, 1.0], 0.0))
    assert abs(narrow[1]) > 0.999 and abs(long[0]) > 0.999


def test_pinch_centres_lie_midway_across_in_the_central_half():
    _, table, p, _ = _slab()
    centres = pinch_centres(p, table, PinchSettings(centres=3))
    assert len(centres) == 3
    for c in centres:
        assert abs(c[1]) < 0.003  # midway across the 5.5 cm width
        assert abs(c[0]) <= 0.25 * BOX_M[0] + 1e-9 or abs(c[0]) <= NEAR_M  # in the central half of the length
        assert table.height_m(c[None])[0] == pytest.approx(BOX_M[2] / 2, abs=1e-3)  # half the height


def test_a_pinch_of_a_thin_slab_on_the_table_touches_with_the_thumb_and_two_fingers():
    # an 8 mm slab is reached only with the fingertips sunk 1.5 mm into the table and the open
    # hand arriving on it (not the defaults since the executed tips pressed the table too hard)
    obj, table, p, _ = _slab()
    scene = GraspScene(obj)
    r = sample_pinch_grasps(scene, p, table, PinchSettings(centres=1, yaws_deg=(0.0,), tilts_deg=(0.0, 25.0),
                                                           tip_depth_m=0.0015, pregrasp_tip_gap_m=0.0))
    assert r.grasps, "no candidate"
    gated = [g for g in r.grasps if g.energies["gate"] > 0]
    assert gated, f"no candidate meets the touch rule: {[g.label for g in r.grasps]}"
    tips = table.with_tip_contact(0.0015)
    for g in r.grasps:  # every candidate keeps to the tip-contact rule, at the grasp and at the squeeze
        for q in (g.q_grasp_rad, g.q_squeeze_rad):
            scene.set_grasp(g.T_obj_palm, q)
            rest, tip = scene.lowest_heights_m(table)
            assert rest >= DEFAULT_SUPPORT_CLEARANCE_M - 1e-6
            assert tip >= -tips.tip_depth_m - 1e-6
    best = gated[0]
    scene.set_grasp(best.T_obj_palm, best.q_grasp_rad)
    d = scene.distances(distmax=0.01)
    assert d["thumb"] <= 0.002 and sum(d[f] <= 0.002 for f in ("index", "middle", "ring", "little")) >= 2
    assert best.T_obj_palm[2, 2] < -0.8  # from above


def test_by_default_the_open_hand_arrives_above_the_table_and_the_fingertips_never_sink_into_it():
    # a 2.5 cm bar (a hammer's handle, a paper ball): the pregrasp tips 2 mm clear, the closed ones on the table at most
    obj, table, p, _ = _slab((0.11, 0.03, 0.025))
    scene = GraspScene(obj)
    settings = PinchSettings(centres=1, yaws_deg=(0.0,), tilts_deg=(0.0,))
    r = sample_pinch_grasps(scene, p, table, settings)
    gated = [g for g in r.grasps if g.energies["gate"] > 0]
    assert gated, f"no candidate meets the touch rule: {[g.label for g in r.grasps]}"
    for g in r.grasps:
        scene.set_grasp(g.T_obj_palm, g.q_pregrasp_rad)
        rest, tip = scene.lowest_heights_m(table)
        assert tip >= settings.pregrasp_tip_gap_m - 1e-4 and rest >= DEFAULT_SUPPORT_CLEARANCE_M - 1e-6
        for q in (g.q_grasp_rad, g.q_squeeze_rad):
            scene.set_grasp(g.T_obj_palm, q)
            assert scene.lowest_heights_m(table)[1] >= -1e-6
    with pytest.raises(GraspError, match="pregrasp_tip_gap_m"):
        PinchSettings(pregrasp_tip_gap_m=-0.001)


def test_the_tip_rule_lets_a_fingertip_touch_but_not_the_palm():
    plane = SupportPlane([0.0, 0.0, 1.0], 0.0)
    tips = plane.with_tip_contact(0.0015)
    assert not plane.clears_hand(0.01, 0.0) and tips.clears_hand(0.01, 0.0)  # a fingertip on the table
    assert tips.clears_hand(0.01, -0.0015) and not tips.clears_hand(0.01, -0.002)  # but not through it
    assert not tips.clears_hand(0.005, 0.01)  # the palm and proximal links keep the clearance
    with pytest.raises(GraspError, match="tip_depth_m"):
        SupportPlane([0.0, 0.0, 1.0], 0.0, tip_depth_m=-0.001)


def test_a_squeeze_into_the_table_is_cut_back():
    obj, table, p, _ = _slab()
    scene = GraspScene(obj)
    r = sample_pinch_grasps(scene, p, table, PinchSettings(centres=1, yaws_deg=(0.0,), tilts_deg=(0.0,)))
    g = r.grasps[0]
    deep = np.minimum(g.q_grasp_rad + 0.6, 1.6)
    cut = limit_squeeze_on_support(scene, g.T_obj_palm, g.q_grasp_rad, deep, table.with_tip_contact())
    scene.set_grasp(g.T_obj_palm, cut)
    assert scene.hand_clears(table.with_tip_contact())
    assert np.all(cut >= g.q_grasp_rad - 1e-12) and np.all(cut <= deep + 1e-12)
