"""Points, boxes and ray votes in one view: visible centres, the occlusion rule, noise statistics."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zerodex.sim.sim_vlm.pointing import (
    box_in_view,
    mask_box_px,
    noisy_box_yx_1000,
    point_in_view,
    ray_votes,
    visible_centre_px,
)
from zerodex.sim.sim_vlm.profile import load_profile
from zerodex.sim.sim_vlm.rng import query_rng

from .sim_vlm_toy import build_truth, toy_cameras

DEFAULT = load_profile("default")
PERFECT = load_profile("perfect")


def test_visible_centre_is_the_centroid_of_a_convex_mask():
    mask = np.zeros((20, 30), bool)
    mask[4:9, 10:21] = True
    np.testing.assert_allclose(visible_centre_px(mask), [15.0, 6.0])


def test_visible_centre_of_a_ring_is_the_ring_pixel_nearest_the_centroid():
    vv, uu = np.mgrid[0:41, 0:41]
    r = np.hypot(uu - 20, vv - 20)
    mask = (r >= 10) & (r <= 12)
    uv = visible_centre_px(mask)
    assert mask[int(uv[1]), int(uv[0])]
    assert 10 <= np.hypot(uv[0] - 20, uv[1] - 20) <= 12


@given(st.lists(st.tuples(st.integers(0, 29), st.integers(0, 19), st.integers(1, 8), st.integers(1, 8)), min_size=1, max_size=4))
def test_visible_centre_always_lies_on_the_mask(rects):
    mask = np.zeros((20, 30), bool)
    for u, v, w, h in rects:
        mask[v : v + h, u : u + w] = True
    uv = visible_centre_px(mask)
    assert mask[int(np.rint(uv[1])), int(np.rint(uv[0]))]


def test_visible_centre_of_an_empty_mask_is_none():
    assert visible_centre_px(np.zeros((5, 5), bool)) is None


def test_perfect_point_is_the_centre_of_the_visible_portion(toy_truth):
    front = toy_truth.view("front")
    grasp = toy_truth.object("mug_0").surface("grasp")
    out = point_in_view(front, grasp, PERFECT, query_rng(0, "t"))
    assert out.reason == "visible"
    np.testing.assert_allclose(out.uv_px, visible_centre_px(front.mask(grasp.labels)))
    assert out.surface_label == 1


def test_point_is_view_dependent_it_lands_on_the_part_visible_portion(toy_truth):
    # In "left" the grasp part's projected centre lies on the mug body, but the answer lands on the
    # visible sliver of the grasp part, not on its projected centre.
    left = toy_truth.view("left")
    grasp = toy_truth.object("mug_0").surface("grasp")
    proj_uv = left.camera.project_points(grasp.centre_world[None])[0]
    assert left.label_at(proj_uv) == 2
    assert grasp.fraction_in("left") >= 0.3
    out = point_in_view(left, grasp, PERFECT, query_rng(0, "t"))
    assert out.reason == "visible" and out.surface_label == 1
    assert np.linalg.norm(out.uv_px - proj_uv) > 3.0


def test_point_noise_std_matches_sigma_and_scales_with_resolution():
    for size, sigma in (((640, 480), 8.0), ((1280, 960), 16.0)):
        truth = build_truth(toy_cameras(*size))
        view = truth.view("front")
        body = truth.object("mug_1").surface("body")
        pts = np.array([point_in_view(view, body, DEFAULT, query_rng(s, "noise")).uv_px for s in range(3000)])
        aimed = visible_centre_px(view.mask(body.labels))
        np.testing.assert_allclose(pts.mean(axis=0), aimed, atol=4 * sigma / np.sqrt(3000))
        np.testing.assert_allclose(pts.std(axis=0), [sigma, sigma], rtol=0.06)
        assert abs(np.corrcoef(pts.T)[0, 1]) < 0.06


def test_occluded_part_yields_occluder_point_or_null_at_the_profile_rates(toy_truth):
    view = toy_truth.view("occluded")
    grasp = toy_truth.object("mug_0").surface("grasp")
    assert grasp.fraction_in("occluded") < 0.3
    outs = [point_in_view(view, grasp, DEFAULT, query_rng(s, "occ")) for s in range(4000)]
    reasons = [o.reason for o in outs]
    share = reasons.count("surface_at_centre") / len(outs)
    assert reasons.count("surface_at_centre") + reasons.count("occluded_null") == len(outs)
    assert share == pytest.approx(0.6, abs=3.5 * np.sqrt(0.24 / 4000))
    hits = [o for o in outs if o.reason == "surface_at_centre"]
    assert {o.surface_label for o in hits} == {5}  # the box in front of it
    assert all(o.uv_px is None for o in outs if o.reason == "occluded_null")


def test_perfect_profile_answers_null_for_an_occluded_part(toy_truth):
    out = point_in_view(toy_truth.view("occluded"), toy_truth.object("mug_0").surface("grasp"), PERFECT, query_rng(1, "x"))
    assert out.uv_px is None and out.reason == "occluded_null"


def test_part_out_of_frame_yields_null(toy_truth):
    from zerodex.sim.sim_vlm.truth import SurfaceTruth

    grasp = toy_truth.object("mug_0").surface("grasp")
    far = SurfaceTruth("mug_0", "grasp", grasp.labels, np.array([5.0, 5.0, 0.0]), {"front": 0.0})
    for s in range(50):
        assert point_in_view(toy_truth.view("front"), far, DEFAULT, query_rng(s, "oof")).reason == "out_of_frame"


def test_noisy_points_are_clipped_into_the_image(toy_truth):
    view = toy_truth.view("front")
    hard = DEFAULT.model_copy(update={"point": DEFAULT.point.model_copy(update={"sigma_px_at_640x480": 5000.0})})
    body = toy_truth.object("mug_0").surface("body")
    for s in range(100):
        out = point_in_view(view, body, hard, query_rng(s, "clip"))
        y, x = out.yx_1000(view.camera)
        assert 0.0 <= y <= 1000.0 and 0.0 <= x <= 1000.0


def test_mask_box_spans_pixel_edges():
    mask = np.zeros((10, 10), bool)
    mask[2:5, 3:8] = True
    np.testing.assert_array_equal(mask_box_px(mask), [2.5, 1.5, 7.5, 4.5])
    assert mask_box_px(np.zeros((3, 3), bool)) is None


def test_box_edge_noise_is_ten_percent_of_the_box_size(toy_truth):
    cam = toy_truth.view("front").camera
    box = np.array([100.0, 200.0, 300.0, 240.0])  # 200 px wide, 40 px tall
    boxes = np.array([noisy_box_yx_1000(box, cam, DEFAULT, query_rng(s, "box")) for s in range(3000)])
    y1, x1, y2, x2 = boxes.T
    px = lambda v, n: v / 1000.0 * n - 0.5
    assert np.std(px(x1, 640)) == pytest.approx(20.0, rel=0.07)
    assert np.std(px(y2, 480)) == pytest.approx(4.0, rel=0.07)
    assert np.all(y1 <= y2) and np.all(x1 <= x2)
    exact = noisy_box_yx_1000(box, cam, PERFECT, query_rng(0, "box"))
    np.testing.assert_allclose(exact, [(200.5) / 480 * 1000, 100.5 / 640 * 1000, 240.5 / 480 * 1000, 300.5 / 640 * 1000])


def test_box_follows_the_point_visible_part_or_occluder_or_null(toy_truth):
    grasp = toy_truth.object("mug_0").surface("grasp")
    label_groups = {1: (1,), 2: (2,), 5: (5,)}
    front = toy_truth.view("front")
    pt = point_in_view(front, grasp, PERFECT, query_rng(0, "p"))
    box = box_in_view(front, pt, grasp, label_groups, PERFECT, query_rng(0, "b"))
    (y1, x1), (y2, x2) = front.camera.pixels_to_yx_1000(mask_box_px(front.mask((1,))).reshape(2, 2))
    np.testing.assert_allclose(box, [y1, x1, y2, x2])
    occ = toy_truth.view("occluded")
    always = DEFAULT.model_copy(update={"occlusion": DEFAULT.occlusion.model_copy(update={"occluder_probability": 1.0})})
    pt = point_in_view(occ, grasp, always, query_rng(0, "p"))
    box = box_in_view(occ, pt, grasp, label_groups, PERFECT, query_rng(0, "b"))
    (y1, x1), (y2, x2) = occ.camera.pixels_to_yx_1000(mask_box_px(occ.mask((5,))).reshape(2, 2))
    np.testing.assert_allclose(box, [y1, x1, y2, x2])
    null_pt = point_in_view(occ, grasp, PERFECT, query_rng(0, "p"))
    assert box_in_view(occ, null_pt, grasp, label_groups, DEFAULT, query_rng(0, "b")) is None


def test_ray_votes_are_the_nearest_visible_candidates_best_first(toy_truth):
    cam = toy_truth.view("front").camera
    cands = np.array([[100.0, 100.0], [110.0, 100.0], [130.0, 100.0], [105.0, 100.0], [101.0, 100.0], [np.nan, np.nan], [-50.0, 3.0]])
    idx = np.array([10, 11, 12, 13, 14, 15, 16])
    visible = np.array([True, True, True, True, False, True, True])
    assert ray_votes(np.array([100.0, 100.0]), cands, idx, visible, cam, 3) == (10, 13, 11)
    assert ray_votes(np.array([100.0, 100.0]), cands, idx, None, cam, 2) == (10, 14)
    assert ray_votes(np.array([-40.0, 3.0]), cands, idx, visible, cam, 1) == (10,)
    assert ray_votes(None, cands, idx, visible, cam, 3) == ()
    # equal distances break by the smaller index
    assert ray_votes(np.array([120.0, 100.0]), cands[:3], idx[:3], None, cam, 2) == (11, 12)


def _region_view(seen_label: int) -> tuple:
    """A 640x480 view whose centre pixel shows `seen_label`; a container (labels 1 rim, 2 floor) fills the middle."""
    from zerodex.sim.sim_vlm.truth import LabelledView, SurfaceTruth

    from .sim_vlm_toy import make_camera

    cam = make_camera("top", np.array([0.0, 0.01, 1.0]), np.array([0.0, 0.0, 0.0]))
    labels = np.zeros((480, 640), np.int32)
    labels[140:340, 220:420] = 1
    labels[235:245, 315:325] = seen_label
    opening = SurfaceTruth("bin_0", "opening", (2,), np.zeros(3), {"top": 0.02}, aim="region", owner_labels=(1, 2))
    return LabelledView(cam, labels), opening


def test_region_is_aimed_at_its_projected_centre_through_its_own_walls():
    view, opening = _region_view(seen_label=1)  # the floor is hidden; the rim is seen at the centre
    out = point_in_view(view, opening, PERFECT, query_rng(0, "r"))
    assert out.reason == "visible"
    np.testing.assert_allclose(out.aimed_uv_px, np.rint(view.camera.project_points(np.zeros((1, 3)))[0]))


def test_region_hidden_by_another_object_follows_the_occlusion_rule():
    view, opening = _region_view(seen_label=7)
    outs = [point_in_view(view, opening, DEFAULT, query_rng(s, "r")).reason for s in range(1000)]
    assert set(outs) == {"surface_at_centre", "occluded_null"}
    assert outs.count("surface_at_centre") / 1000 == pytest.approx(0.6, abs=0.06)


def test_group_is_aimed_at_the_centroid_of_its_visible_pixels_even_between_instances():
    from zerodex.sim.sim_vlm.truth import LabelledView, SurfaceTruth

    from .sim_vlm_toy import make_camera

    cam = make_camera("top", np.array([0.0, 0.01, 1.0]), np.array([0.0, 0.0, 0.0]))
    labels = np.zeros((480, 640), np.int32)
    labels[100:110, 100:110] = 3
    labels[100:110, 300:310] = 4
    debris = SurfaceTruth("debris", None, (3, 4), np.zeros(3), {"top": 1.0}, aim="centroid")
    out = point_in_view(LabelledView(cam, labels), debris, PERFECT, query_rng(0, "g"))
    np.testing.assert_allclose(out.uv_px, [204.5, 104.5])
    assert out.surface_label == 0  # the table between the two pieces


def test_group_with_members_counts_each_instance_once_not_by_its_pixels():
    from zerodex.sim.sim_vlm.truth import LabelledView, SurfaceTruth

    from .sim_vlm_toy import make_camera

    cam = make_camera("top", np.array([0.0, 0.01, 1.0]), np.array([0.0, 0.0, 0.0]))
    labels = np.zeros((480, 640), np.int32)
    labels[100:130, 100:130] = 3  # a big piece (900 px) centred at (114.5, 114.5)
    labels[100:110, 300:310] = 4  # a small one (100 px) centred at (304.5, 104.5)
    debris = SurfaceTruth("debris", None, (3, 4), np.zeros(3), {"top": 1.0}, aim="centroid", members=((3,), (4,)))
    out = point_in_view(LabelledView(cam, labels), debris, PERFECT, query_rng(0, "g"))
    np.testing.assert_allclose(out.uv_px, [209.5, 109.5])
