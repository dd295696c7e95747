import cv2
import numpy as np
import pytest

from zerodex.geometry.camera import Camera, intrinsics_from_vertical_fov
from zerodex.grounding.baseline_rgbd import (
    StereoParams,
    lift_pixel_stereo,
    lift_pixel_with_depth,
    stereo_depth_sgbm,
)
from zerodex.grounding.errors import DepthLiftError, StereoDepthError

W, H = 640, 480
K = intrinsics_from_vertical_fov(W, H, np.deg2rad(55))


def _rot(axis, deg):
    return cv2.Rodrigues(np.asarray(axis, float) * np.deg2rad(deg))[0]


def _pose(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


# A camera 1 m above a table-like plane, looking down at 60 deg; the right camera 8 cm to its right,
# slightly toed in and rolled so that rectification has work to do.
BASE = _pose(_rot([1, 0, 0], -150), [0.0, -0.6, 1.0])
LEFT = Camera("left", K, W, H, BASE, dist=np.array([-0.05, 0.01, 0.0005, -0.0003, 0.0]))
RIGHT = Camera("right", K, W, H, BASE @ _pose(_rot([0.2, 1, 0.3], -1.5), [0.08, 0.002, 0.001]))

PLANE_POINT = np.array([0.0, 0.0, 0.0])
PLANE_NORMAL = np.array([0.0, 0.2, 1.0]) / np.linalg.norm([0.0, 0.2, 1.0])
E1 = np.cross([0.0, 1.0, 0.0], PLANE_NORMAL)
E1 /= np.linalg.norm(E1)
E2 = np.cross(PLANE_NORMAL, E1)
TEXTURE_SIZE_M = 3.0
TEXTURE_PX = 2048


def _texture(seed=0):
    rng = np.random.default_rng(seed)
    noise = rng.random((TEXTURE_PX, TEXTURE_PX, 3)).astype(np.float32)
    fine = cv2.GaussianBlur(noise, (0, 0), 1.5)
    coarse = cv2.GaussianBlur(noise[..., ::-1].copy(), (0, 0), 8.0)
    img = 0.5 + 5.0 * (fine - 0.5) + 6.0 * (coarse - 0.5)
    return np.clip(img * 255, 0, 255).astype(np.uint8)


TEXTURE = _texture()


def render_plane(cam):
    """Analytic image and z-depth of the textured plane: each pixel's ray meets the plane."""
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    o, d = cam.pixels_to_rays_world(uv)
    s = ((PLANE_POINT - o) @ PLANE_NORMAL) / (d @ PLANE_NORMAL)
    X = o + s[:, None] * d
    a = ((X - PLANE_POINT) @ E1 / TEXTURE_SIZE_M + 0.5) * TEXTURE_PX
    b = ((X - PLANE_POINT) @ E2 / TEXTURE_SIZE_M + 0.5) * TEXTURE_PX
    img = cv2.remap(TEXTURE, a.reshape(H, W).astype(np.float32), b.reshape(H, W).astype(np.float32), cv2.INTER_CUBIC)
    depth = cam.transform_world_to_cam(X)[:, 2].reshape(H, W).astype(np.float32)
    return img, depth


@pytest.fixture(scope="module")
def stereo_pair():
    left_img, left_depth = render_plane(LEFT)
    right_img, _ = render_plane(RIGHT)
    return left_img, right_img, left_depth


def test_stereo_depth_of_a_textured_plane_is_within_a_few_percent(stereo_pair):
    left_img, right_img, truth = stereo_pair
    stereo = stereo_depth_sgbm(left_img, right_img, LEFT, RIGHT)
    assert stereo.baseline_m == pytest.approx(np.linalg.norm([0.08, 0.002, 0.001]), rel=1e-3)
    valid = stereo.depth_m > 0
    # The right camera does not see a band at the left edge; elsewhere nearly every pixel gets depth.
    assert valid[:, 80:].mean() > 0.9
    rel = np.abs(stereo.depth_m[valid] - truth[valid]) / truth[valid]
    assert np.median(rel) < 0.01
    assert np.percentile(rel, 95) < 0.03


def test_stereo_lift_recovers_the_plane_point(stereo_pair):
    left_img, right_img, truth = stereo_pair
    uv = np.array([400.3, 260.7])
    lift, _ = lift_pixel_stereo(left_img, right_img, LEFT, RIGHT, uv)
    exact = lift_pixel_with_depth(LEFT, uv, truth)
    assert lift.method == "rgbd_stereo" and exact.method == "rgbd_exact"
    distance = np.linalg.norm(exact.point_world - LEFT.center_world)
    assert np.linalg.norm(lift.point_world - exact.point_world) < 0.02 * distance
    # The exact lift lies on the plane.
    assert abs((exact.point_world - PLANE_POINT) @ PLANE_NORMAL) < 2e-3


def test_exact_depth_lift_inverts_projection():
    rng = np.random.default_rng(1)
    depth = np.full((H, W), 1.3, np.float32)
    uv = np.array([123.0, 321.0])
    lift = lift_pixel_with_depth(LEFT, uv, depth, window_px=1)
    proj = LEFT.project(lift.point_world[None])
    assert np.allclose(proj.uv_px[0], uv, atol=1e-6)
    assert proj.depth_m[0] == pytest.approx(1.3, abs=1e-6)
    depth2 = rng.uniform(0.5, 2.0, (H, W)).astype(np.float32)
    lift2 = lift_pixel_with_depth(LEFT, uv, depth2, window_px=1)
    assert lift2.depth_m == pytest.approx(float(depth2[321, 123]))


def test_window_median_ignores_zero_and_nan():
    depth = np.zeros((H, W), np.float32)
    depth[98:103, 198:203] = [[1.0, 1.1, np.nan, 0.0, 9.0]] * 5
    lift = lift_pixel_with_depth(LEFT, np.array([200.0, 100.0]), depth)
    assert lift.n_valid == 15
    assert lift.depth_m == pytest.approx(1.1)


def test_window_grows_over_holes_only_when_asked():
    depth = np.zeros((H, W), np.float32)
    depth[100, 206] = 1.5  # 6 px right of the pixel: outside 5x5 and 9x9, inside 13x13
    with pytest.raises(DepthLiftError, match="5x5 window"):
        lift_pixel_with_depth(LEFT, np.array([200.0, 100.0]), depth)
    with pytest.raises(DepthLiftError, match="9x9 window"):
        lift_pixel_with_depth(LEFT, np.array([200.0, 100.0]), depth, max_window_px=11)
    lift = lift_pixel_with_depth(LEFT, np.array([200.0, 100.0]), depth, max_window_px=21)
    assert lift.window_px == 13 and lift.depth_m == pytest.approx(1.5)


def test_no_valid_depth_is_a_typed_failure():
    depth = np.zeros((H, W), np.float32)
    depth[0, 0] = np.nan
    with pytest.raises(DepthLiftError, match="no valid depth .* 5x5 window at pixel \\(10.0, 20.0\\)") as exc:
        lift_pixel_with_depth(LEFT, np.array([10.0, 20.0]), depth)
    assert exc.value.reason == "no_valid_depth"
    with pytest.raises(DepthLiftError, match="outside the 640x480 image") as exc:
        lift_pixel_with_depth(LEFT, np.array([700.0, 20.0]), depth)
    assert exc.value.reason == "pixel_outside_image"
    with pytest.raises(DepthLiftError, match="depth image is"):
        lift_pixel_with_depth(LEFT, np.array([10.0, 20.0]), depth[:10])


def test_swapped_or_vertical_pairs_are_rejected():
    img = np.zeros((H, W, 3), np.uint8)
    with pytest.raises(StereoDepthError, match="swap left and right"):
        stereo_depth_sgbm(img, img, RIGHT, LEFT)
    below = Camera("below", K, W, H, BASE @ _pose(np.eye(3), [0.0, 0.1, 0.0]))
    with pytest.raises(StereoDepthError, match="vertical"):
        stereo_depth_sgbm(img, img, LEFT, below)
    with pytest.raises(StereoDepthError, match="image is 320x240"):
        stereo_depth_sgbm(img[:240, :320], img, LEFT, RIGHT)
    with pytest.raises(StereoDepthError, match="block_size"):
        StereoParams(block_size=4)
