import numpy as np
import pytest

from tests.grounding.helpers import HEIGHT, WIDTH, look_at_camera, textured_image
from zerodex.grounding.errors import MarkerError
from zerodex.geometry.rays import ray_candidates as geometry_ray_candidates
from zerodex.grounding.markers import (
    MarkerStyle,
    draw_candidates_in_view,
    draw_markers,
    draw_ray_candidates,
    scaled_style,
)

REF = look_at_camera("ref", [0.0, -0.9, 0.7])
SIDE = look_at_camera("side", [0.9, -0.2, 0.6])


def ray_candidates(uv=(330.0, 250.0)):
    o, d = REF.pixels_to_rays_world(np.array([uv]))
    depths = np.arange(0.5, 2.0001, 0.05)
    return o[0] + depths[:, None] * d[0]


def _dot_clearance(view, style):
    st = scaled_style(style, WIDTH, HEIGHT)
    return st.dot_radius_px + 2.0 * max(1, st.font_thickness)


def _assert_no_overlaps(view, style=MarkerStyle()):
    boxes = [m.label_box_px for m in view.markers]
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            A, B = boxes[a], boxes[b]
            disjoint = A[2] <= B[0] or B[2] <= A[0] or A[3] <= B[1] or B[3] <= A[1]
            assert disjoint, f"labels {view.markers[a].index} and {view.markers[b].index} overlap: {A} {B}"
    r = _dot_clearance(view, style)
    dots = np.array([m.uv_px for m in view.markers])
    for m in view.markers:
        u0, v0, u1, v1 = m.label_box_px
        nearest = np.clip(dots, [u0 - 0.5, v0 - 0.5], [u1 - 0.5, v1 - 0.5])
        dist = np.linalg.norm(dots - nearest, axis=1)
        assert np.all(dist >= r - 1e-9), f"label {m.index} covers a dot"
        assert 0 <= u0 and 0 <= v0 and u1 <= WIDTH and v1 <= HEIGHT


def test_labels_cover_neither_each_other_nor_any_dot():
    view = draw_candidates_in_view(textured_image(0), SIDE, ray_candidates())
    assert len(view.markers) >= 15
    _assert_no_overlaps(view)


def test_each_label_is_clearly_nearest_its_own_dot():
    view = draw_candidates_in_view(textured_image(0), SIDE, ray_candidates())
    dots = np.array([m.uv_px for m in view.markers])
    for k, m in enumerate(view.markers):
        u0, v0, u1, v1 = m.label_box_px
        nearest = np.clip(dots, [u0 - 0.5, v0 - 0.5], [u1 - 0.5, v1 - 0.5])
        dist = np.linalg.norm(dots - nearest, axis=1)
        others = np.delete(dist, k)
        assert np.all(others >= dist[k] + 3.0 - 1e-9), f"label {m.index} is as near another dot"


def test_dot_is_drawn_at_the_exact_projected_pixel():
    cands = ray_candidates()
    view = draw_candidates_in_view(textured_image(1), SIDE, cands)
    proj = SIDE.project(cands)
    for m in view.markers:
        assert np.allclose(m.uv_px, proj.uv_px[m.index])
        u, v = int(round(m.uv_px[0])), int(round(m.uv_px[1]))
        assert tuple(view.image[v, u]) == (255, 32, 32)


def test_candidates_outside_image_or_behind_camera_are_left_out():
    cam = SIDE
    inside = cam.pixels_at_depth_to_world(np.array([[100.0, 100.0], [500.0, 300.0]]), np.array([1.0, 1.2]))
    outside = cam.pixels_at_depth_to_world(np.array([[-40.0, 100.0], [700.0, 300.0]]), np.array([1.0, 1.0]))
    behind = (cam.center_world - 0.5 * cam.forward_world)[None, :]
    cands = np.vstack([inside, outside, behind])
    view = draw_candidates_in_view(textured_image(2), cam, cands, indices=np.array([7, 8, 9, 10, 11]))
    assert view.drawn_indices == (7, 8)
    assert view.omitted_outside == (9, 10, 11)
    assert view.omitted_crowded == ()


def test_drawing_is_deterministic_and_leaves_input_untouched():
    img = textured_image(3)
    before = img.copy()
    a = draw_candidates_in_view(img, SIDE, ray_candidates())
    b = draw_candidates_in_view(img, SIDE, ray_candidates())
    assert np.array_equal(img, before)
    assert np.array_equal(a.image, b.image)
    assert a.markers == b.markers
    assert not np.array_equal(a.image, img)


def test_dense_candidates_are_thinned_and_reported():
    uv = np.stack([np.linspace(200, 260, 40), np.full(40, 240.0)], axis=1)
    view = draw_markers(textured_image(4), uv)
    drawn = set(view.drawn_indices)
    assert 2 <= len(drawn) < 40
    assert drawn | set(view.omitted_crowded) == set(range(40))
    assert not drawn & set(view.omitted_crowded)
    kept = np.array([m.uv_px for m in view.markers])
    gaps = np.linalg.norm(kept[:, None] - kept[None], axis=2) + np.eye(len(kept)) * 1e9
    assert gaps.min() >= scaled_style(MarkerStyle(), WIDTH, HEIGHT).min_spacing_px
    _assert_no_overlaps(view)


def test_max_markers_caps_the_drawn_count():
    uv = np.stack([np.linspace(40, 600, 20), np.linspace(40, 440, 20)], axis=1)
    view = draw_markers(textured_image(5), uv, style=MarkerStyle(max_markers=5))
    assert view.drawn_indices == (0, 1, 2, 3, 4)
    assert view.omitted_crowded == tuple(range(5, 20))


def test_label_pixels_are_dark_text_on_white():
    view = draw_markers(textured_image(6), np.array([[320.0, 240.0]]), indices=np.array([12]))
    u0, v0, u1, v1 = view.marker(12).label_box_px
    patch = view.image[v0 + 1 : v1 - 1, u0 + 1 : u1 - 1].astype(int).sum(axis=2)
    assert (patch > 700).mean() > 0.4 and (patch < 150).mean() > 0.05


@pytest.mark.parametrize(
    "image, uv, message",
    [
        (np.zeros((480, 640), np.uint8), np.zeros((1, 2)), "uint8 RGB"),
        (np.zeros((480, 640, 3), np.float32), np.zeros((1, 2)), "uint8 RGB"),
        (np.zeros((480, 640, 3), np.uint8), np.zeros((1, 3)), "(N, 2)"),
    ],
)
def test_bad_input_is_a_marker_error(image, uv, message):
    with pytest.raises(MarkerError, match=message.replace("(", r"\(").replace(")", r"\)")):
        draw_markers(image, uv)


def test_image_of_wrong_size_for_camera_is_rejected():
    with pytest.raises(MarkerError, match="image is 320x240 but the camera is 640x480"):
        draw_candidates_in_view(np.zeros((240, 320, 3), np.uint8), SIDE, ray_candidates())


def test_high_resolution_scales_marker_sizes():
    big = look_at_camera("big", [0.9, -0.2, 0.6], width=1280, height=960)
    small = draw_candidates_in_view(textured_image(7), SIDE, ray_candidates())
    large = draw_candidates_in_view(textured_image(7, 1280, 960), big, ray_candidates())
    w_small = np.mean([m.label_box_px[3] - m.label_box_px[1] for m in small.markers])
    w_large = np.mean([m.label_box_px[3] - m.label_box_px[1] for m in large.markers])
    assert 1.6 < w_large / w_small < 2.4


def test_ray_candidates_from_geometry_draw_like_projected_points():
    rays = geometry_ray_candidates([REF, SIDE], "ref", np.array([330.0, 250.0]))
    a = draw_ray_candidates(textured_image(8), rays, "side")
    b = draw_candidates_in_view(textured_image(8), SIDE, rays.points_world)
    assert a.markers == b.markers and np.array_equal(a.image, b.image)


def test_renumbered_markers_keep_the_dots_and_map_shown_numbers_back():
    from zerodex.grounding.markers import renumbering

    img = textured_image(3)
    pts = ray_candidates()
    first = draw_candidates_in_view(img, SIDE, pts)
    numbers = renumbering(len(pts), seed=7)
    assert sorted(numbers.tolist()) == list(range(len(pts), 2 * len(pts)))
    assert not set(numbers.tolist()) & set(range(len(pts)))
    again = draw_markers(img, SIDE.project(pts).uv_px, valid=SIDE.project(pts).in_image, numbers=numbers)
    assert set(again.drawn_indices) <= set(first.drawn_indices) and len(again.markers) >= len(first.markers) - 2
    for m in again.markers:
        assert m.shown == numbers[m.index] and m.label == str(numbers[m.index])
        assert again.index_of_shown(m.shown) == m.index
    assert again.index_of_shown(0) is None
    assert not np.array_equal(again.image, first.image)
    _assert_no_overlaps(again)


def test_numbers_must_be_distinct_integers():
    with pytest.raises(MarkerError, match="numbers must be"):
        draw_markers(textured_image(0), np.array([[100.0, 100.0], [300.0, 200.0]]), numbers=np.array([5, 5]))
