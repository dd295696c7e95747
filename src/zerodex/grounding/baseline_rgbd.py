"""The single-view RGB-D baseline: a reference-view pixel lifted to 3D with that view's depth.

Depth comes either from a depth image given with the capture (the simulator's exact depth, the
upper-bound variant) or from the rig's stereo pair by OpenCV StereoSGBM: both images are rectified
with cv2.stereoRectify, the disparity is computed, and depth is reprojected into the left
(reference) camera frame on its original, unrectified pixel grid. Depth is z in the camera frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.grounding.errors import DepthLiftError, StereoDepthError

DEFAULT_WINDOW_PX = 5


@dataclass(frozen=True, eq=False)
class DepthLift:
    """A pixel lifted with depth.

    point_world: (3,) metres; depth_m: the median z over the window; uv_px: (2,) the pixel;
    n_valid: valid depth samples in the window; method: "rgbd_exact" or "rgbd_stereo".
    """

    point_world: np.ndarray
    depth_m: float
    uv_px: np.ndarray
    n_valid: int
    window_px: int
    camera: str
    method: str


@dataclass(frozen=True)
class StereoParams:
    """StereoSGBM settings. The disparity range covers depths down to `min_depth_m`.

    alpha: cv2.stereoRectify's free scaling (1 keeps every source pixel in the rectified image, so
    every left pixel can get a depth). block_size: matching window (odd). P1/P2 follow OpenCV's
    advice, 8 and 32 times block_size squared. min_texture_std: disparities where the rectified
    left image's grey-level standard deviation over a (block_size + 2)^2 window is below this are
    dropped (textureless patches match anywhere); 0 keeps all.
    """

    min_depth_m: float = 0.3
    block_size: int = 5
    uniqueness_ratio: int = 10
    speckle_window_size: int = 100
    speckle_range: int = 2
    disp12_max_diff: int = 1
    alpha: float = 1.0
    max_disparities: int = 512
    min_texture_std: float = 0.5

    def __post_init__(self) -> None:
        if not (self.min_depth_m > 0):
            raise StereoDepthError(f"StereoParams.min_depth_m must be positive, got {self.min_depth_m}")
        if self.block_size < 1 or self.block_size % 2 == 0:
            raise StereoDepthError(f"StereoParams.block_size must be odd and positive, got {self.block_size}")


@dataclass(frozen=True, eq=False)
class StereoDepth:
    """Depth from a rectified stereo pair, in the left camera's frame and original pixel grid.

    depth_m: (H, W) float32 z in the left camera frame, 0 where no disparity was found.
    disparity_rect_px: (H, W) float32 disparity in the rectified left image, NaN where invalid.
    baseline_m: rectified baseline; focal_rect_px: rectified focal length.
    valid_fraction: share of left pixels with a depth.
    """

    depth_m: np.ndarray
    disparity_rect_px: np.ndarray
    baseline_m: float
    focal_rect_px: float
    num_disparities: int
    valid_fraction: float
    left: str
    right: str


def lift_pixel_with_depth(
    camera: Camera,
    uv_px: np.ndarray,
    depth_m: np.ndarray,
    window_px: int = DEFAULT_WINDOW_PX,
    method: str = "rgbd_exact",
    max_window_px: int | None = None,
) -> DepthLift:
    """Lift (2,) pixel `uv_px` of `camera` with the (H, W) z-depth image `depth_m`.

    The depth is the median over a `window_px` x `window_px` window around the nearest pixel
    (clipped at the image border), ignoring 0 and NaN. With `max_window_px`, a window without
    valid depth grows by 4 px steps up to that size before giving up (hole filling for stereo
    maps; `DepthLift.window_px` reports the size used). Raises DepthLiftError when the pixel is
    outside the image or no window holds a valid depth.
    """
    depth = np.asarray(depth_m)
    if depth.shape != (camera.height, camera.width):
        raise DepthLiftError(
            f"camera '{camera.name}': depth image is {depth.shape} but the camera is {camera.height}x{camera.width} (H x W)",
            reason="bad_depth_image",
        )
    if window_px < 1 or window_px % 2 == 0:
        raise DepthLiftError(f"window_px must be odd and positive, got {window_px}", reason="bad_depth_image")
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1)
    if uv.shape != (2,) or not np.all(np.isfinite(uv)) or not camera.contains_pixels(uv[None])[0]:
        raise DepthLiftError(
            f"camera '{camera.name}': pixel {np.asarray(uv_px).tolist()} is outside the {camera.width}x{camera.height} image",
            reason="pixel_outside_image",
        )
    col = int(np.clip(np.rint(uv[0]), 0, camera.width - 1))
    row = int(np.clip(np.rint(uv[1]), 0, camera.height - 1))
    largest = window_px if max_window_px is None else max(window_px, int(max_window_px))
    size = window_px
    while True:
        half = size // 2
        patch = depth[max(0, row - half) : row + half + 1, max(0, col - half) : col + half + 1].astype(np.float64)
        values = patch[np.isfinite(patch) & (patch > 0)]
        if values.size or size + 4 > largest:
            break
        size += 4
    if values.size == 0:
        raise DepthLiftError(
            f"camera '{camera.name}': no valid depth (all 0 or NaN) in the {size}x{size} window at "
            f"pixel ({uv[0]:.1f}, {uv[1]:.1f})"
        )
    z = float(np.median(values))
    point = camera.pixels_at_depth_to_world(uv[None], np.array([z]))[0]
    point.setflags(write=False)
    uv.setflags(write=False)
    return DepthLift(point, z, uv, int(values.size), int(size), camera.name, method)


def stereo_depth_sgbm(
    left_image: np.ndarray,
    right_image: np.ndarray,
    left: Camera,
    right: Camera,
    params: StereoParams = StereoParams(),
) -> StereoDepth:
    """Depth for every pixel of the left camera from a horizontal stereo pair (module docstring).

    `right` must lie to the right of `left` (positive x in the left camera frame after
    rectification); images are (H, W, 3) uint8 RGB of each camera's size, and both cameras must
    share that size. Raises StereoDepthError for a vertical or swapped pair or bad images.
    """
    for cam, img, side in ((left, left_image, "left"), (right, right_image, "right")):
        arr = np.asarray(img)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise StereoDepthError(f"{side} camera '{cam.name}': image must be (H, W, 3) uint8 RGB, got {arr.shape} {arr.dtype}")
        if arr.shape[:2] != (cam.height, cam.width):
            raise StereoDepthError(
                f"{side} camera '{cam.name}': image is {arr.shape[1]}x{arr.shape[0]} but the camera is {cam.width}x{cam.height}"
            )
    if (left.width, left.height) != (right.width, right.height):
        raise StereoDepthError(
            f"stereo pair '{left.name}'/'{right.name}': image sizes differ ({left.width}x{left.height} vs "
            f"{right.width}x{right.height}); rectification needs one size"
        )
    size = (left.width, left.height)
    T_right_left = right.T_cam_world @ left.T_world_cam
    R = T_right_left[:3, :3]
    t = T_right_left[:3, 3]
    if np.linalg.norm(t) < 1e-6:
        raise StereoDepthError(f"stereo pair '{left.name}'/'{right.name}': the cameras share one centre (no baseline)")
    d1 = _dist8(left)
    d2 = _dist8(right)
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        left.K, d1, right.K, d2, size, R, t.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, alpha=params.alpha
    )
    if abs(P2[1, 3]) > 1e-9 * max(1.0, abs(P2[0, 3])):
        raise StereoDepthError(
            f"stereo pair '{left.name}'/'{right.name}': the baseline is vertical ({t.round(4).tolist()} m in the left "
            "frame); only horizontal pairs are supported"
        )
    if P2[0, 3] >= 0:
        raise StereoDepthError(
            f"stereo pair '{left.name}'/'{right.name}': the right camera lies to the left of the left camera "
            f"(baseline {t.round(4).tolist()} m in the left frame); swap left and right"
        )
    f_rect = float(P1[0, 0])
    cx_rect, cy_rect = float(P1[0, 2]), float(P1[1, 2])
    baseline = float(-P2[0, 3] / P2[0, 0])

    map_lx, map_ly = cv2.initUndistortRectifyMap(left.K, d1, R1, P1, size, cv2.CV_32FC1)
    map_rx, map_ry = cv2.initUndistortRectifyMap(right.K, d2, R2, P2, size, cv2.CV_32FC1)
    gray_l = cv2.cvtColor(np.ascontiguousarray(left_image), cv2.COLOR_RGB2GRAY)
    gray_r = cv2.cvtColor(np.ascontiguousarray(right_image), cv2.COLOR_RGB2GRAY)
    rect_l = cv2.remap(gray_l, map_lx, map_ly, cv2.INTER_LINEAR)
    rect_r = cv2.remap(gray_r, map_rx, map_ry, cv2.INTER_LINEAR)

    needed = f_rect * baseline / params.min_depth_m
    num_disp = int(min(params.max_disparities, 16 * int(np.ceil((needed + 1) / 16.0))))
    num_disp = max(16, min(num_disp, 16 * (left.width // 32)))
    bs = params.block_size
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=num_disp,
        blockSize=bs,
        P1=8 * bs * bs,
        P2=32 * bs * bs,
        disp12MaxDiff=params.disp12_max_diff,
        uniquenessRatio=params.uniqueness_ratio,
        speckleWindowSize=params.speckle_window_size,
        speckleRange=params.speckle_range,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    # Pad on the left so that SGBM also matches the first num_disp columns, then crop the padding.
    pad_l = cv2.copyMakeBorder(rect_l, 0, 0, num_disp, 0, cv2.BORDER_REPLICATE)
    pad_r = cv2.copyMakeBorder(rect_r, 0, 0, num_disp, 0, cv2.BORDER_REPLICATE)
    disp = sgbm.compute(pad_l, pad_r)[:, num_disp:].astype(np.float32) / 16.0
    disp[disp <= 0] = np.nan
    if params.min_texture_std > 0:
        # Textureless patches (a plain wall, a black bin) match anywhere: drop their disparities.
        g = rect_l.astype(np.float32)
        mean = cv2.boxFilter(g, -1, (bs + 2, bs + 2))
        var = cv2.boxFilter(g * g, -1, (bs + 2, bs + 2)) - mean * mean
        disp[np.sqrt(np.maximum(var, 0.0)) < params.min_texture_std] = np.nan

    # Map every original left pixel to the rectified image, read its disparity (nearest pixel so
    # that depth edges are not blended), and reproject into the original left camera frame.
    u, v = np.meshgrid(np.arange(left.width, dtype=np.float64), np.arange(left.height, dtype=np.float64))
    pix = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    rect = cv2.undistortPoints(pix, left.K, d1, R=R1, P=P1).reshape(-1, 2)
    map_u = rect[:, 0].reshape(left.height, left.width).astype(np.float32)
    map_v = rect[:, 1].reshape(left.height, left.width).astype(np.float32)
    d = cv2.remap(disp, map_u, map_v, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        z_rect = f_rect * baseline / d
        pts_rect = np.stack(
            [(map_u - cx_rect) / f_rect * z_rect, (map_v - cy_rect) / f_rect * z_rect, z_rect], axis=-1
        )
        z_left = pts_rect @ R1[:, 2]  # z of R1^T @ X_rect: depth in the original left frame
    depth = np.where(np.isfinite(z_left) & (z_left > 0), z_left, 0.0).astype(np.float32)
    return StereoDepth(
        depth_m=depth,
        disparity_rect_px=disp,
        baseline_m=baseline,
        focal_rect_px=f_rect,
        num_disparities=num_disp,
        valid_fraction=float(np.mean(depth > 0)),
        left=left.name,
        right=right.name,
    )


def lift_pixel_stereo(
    left_image: np.ndarray,
    right_image: np.ndarray,
    left: Camera,
    right: Camera,
    uv_px: np.ndarray,
    window_px: int = DEFAULT_WINDOW_PX,
    params: StereoParams = StereoParams(),
    max_window_px: int | None = None,
) -> tuple[DepthLift, StereoDepth]:
    """Lift a left-camera pixel with depth from the stereo pair; returns the lift and the depth map."""
    stereo = stereo_depth_sgbm(left_image, right_image, left, right, params)
    lift = lift_pixel_with_depth(left, uv_px, stereo.depth_m, window_px, "rgbd_stereo", max_window_px)
    return lift, stereo


def _dist8(camera: Camera) -> np.ndarray:
    d = np.zeros(8)
    d[: camera.dist.size] = camera.dist
    return d
