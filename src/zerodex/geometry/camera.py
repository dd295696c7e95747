"""A calibrated pinhole camera in the OpenCV convention (x right, y down, z forward).

Projection of world points, undistortion, back-projection of pixels to world rays and the
conversion between pixels and VLM coordinates all go through `Camera`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zerodex.geometry.errors import GeometryError, RigError
from zerodex.geometry.se3 import ORTHONORMAL_TOLERANCE, invert, rotation_matrix
from zerodex.geometry.vlm_coords import pixels_to_yx_1000, yx_1000_to_pixels

#: Reference image size at which the paper's reprojection threshold (20 px) is stated.
REFERENCE_DIAGONAL_PX = float(np.hypot(640.0, 480.0))
#: Distortion vector lengths OpenCV accepts and this module implements (k1 k2 p1 p2 [k3 [k4 k5 k6]]).
SUPPORTED_DISTORTION_LENGTHS = (0, 4, 5, 8)
#: Sanity bounds on the image size, per side, in pixels.
MIN_IMAGE_SIDE_PX, MAX_IMAGE_SIDE_PX = 1, 100_000
#: Sanity bounds on fx and fy, as multiples of the image's longer side: 0.02 is a pinhole field of
#: view of about 175 degrees across that side, 1000 one of about 0.06 degrees.
MIN_FOCAL_PER_SIDE, MAX_FOCAL_PER_SIDE = 0.02, 1000.0


@dataclass(frozen=True)
class Projection:
    """Result of projecting (N, 3) world points into one camera.

    uv_px: (N, 2) float64 pixel (column, row), with distortion applied; NaN where behind.
    depth_m: (N,) float64 z of each point in the camera frame (metres; <= 0 means behind).
    in_front: (N,) bool, depth above the camera's near limit.
    in_image: (N,) bool, in front and inside the image bounds.
    """

    uv_px: np.ndarray
    depth_m: np.ndarray
    in_front: np.ndarray
    in_image: np.ndarray


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera: intrinsics `K` (3x3), OpenCV distortion `dist`, image size, and pose.

    `T_world_cam` (4x4) takes points from this camera's OpenCV frame to the world frame.
    Validated at construction; arrays are copied and made read-only.
    """

    name: str
    K: np.ndarray
    width: int
    height: int
    T_world_cam: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(0))
    near_m: float = 1e-6

    def __post_init__(self) -> None:
        where = f"camera '{self.name}'"
        if not isinstance(self.name, str) or not self.name:
            raise RigError(f"camera name must be a non-empty string, got {self.name!r}")
        if "/" in self.name or "\\" in self.name or self.name in (".", ".."):
            # Names become file names: images/<name>.png in captures, overlays/<name>.png in runs.
            raise RigError(f"camera name must be a plain file name (no '/' or '\\', not '.' or '..'), got {self.name!r}")
        K = _as_matrix(self.K, (3, 3), where, "K")
        T = _as_matrix(self.T_world_cam, (4, 4), where, "T_world_cam")
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(dist)):
            raise RigError(f"{where}: field 'dist' contains NaN or infinity: {dist.tolist()}")
        if dist.size not in SUPPORTED_DISTORTION_LENGTHS:
            raise RigError(
                f"{where}: field 'dist' has {dist.size} coefficients; supported: "
                f"{', '.join(map(str, SUPPORTED_DISTORTION_LENGTHS))} (OpenCV k1 k2 p1 p2 [k3 [k4 k5 k6]])"
            )
        width = _image_side(self.width, where, "width")
        height = _image_side(self.height, where, "height")
        fx, fy = K[0, 0], K[1, 1]
        if fx <= 0 or fy <= 0:
            raise RigError(f"{where}: field 'K': focal length must be positive, got fx={fx:g}, fy={fy:g}")
        side = max(width, height)
        for axis, f in (("fx", fx), ("fy", fy)):
            if not MIN_FOCAL_PER_SIDE * side <= f <= MAX_FOCAL_PER_SIDE * side:
                raise RigError(
                    f"{where}: field 'K': focal length {axis} = {f:g} px is implausible for a {width}x{height} image "
                    f"(expected {MIN_FOCAL_PER_SIDE:g} to {MAX_FOCAL_PER_SIDE:g} times the longer side, "
                    f"{MIN_FOCAL_PER_SIDE * side:g} to {MAX_FOCAL_PER_SIDE * side:g} px)"
                )
        cx, cy = K[0, 2], K[1, 2]
        if not (0.0 <= cx <= width and 0.0 <= cy <= height):
            raise RigError(
                f"{where}: field 'K': principal point ({cx:g}, {cy:g}) is outside the "
                f"{width}x{height} image"
            )
        if abs(K[1, 0]) > 0 or abs(K[2, 0]) > 0 or abs(K[2, 1]) > 0 or abs(K[2, 2] - 1.0) > 1e-9:
            raise RigError(f"{where}: field 'K' must be upper triangular with K[2,2] = 1, got {K.tolist()}")
        try:
            rotation_matrix(T[:3, :3], "field 'T_world_cam': rotation")
        except GeometryError as exc:
            raise RigError(f"{where}: {exc}") from None
        if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
            raise RigError(f"{where}: field 'T_world_cam': last row must be [0, 0, 0, 1], got {T[3].tolist()}")
        for attr, value in (("K", K), ("T_world_cam", T), ("dist", dist)):
            value = value.copy()
            value.setflags(write=False)
            object.__setattr__(self, attr, value)
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        T_cam_world = invert(T)
        T_cam_world.setflags(write=False)
        object.__setattr__(self, "_T_cam_world", T_cam_world)

    # ----------------------------------------------------------------- properties
    @property
    def T_cam_world(self) -> np.ndarray:
        """4x4 taking world points into this camera's frame."""
        return self._T_cam_world  # type: ignore[attr-defined]

    @property
    def center_world(self) -> np.ndarray:
        """(3,) optical centre in the world frame."""
        return self.T_world_cam[:3, 3].copy()

    @property
    def forward_world(self) -> np.ndarray:
        """(3,) unit optical axis (camera +z) in the world frame."""
        return self.T_world_cam[:3, 2].copy()

    @property
    def has_distortion(self) -> bool:
        return bool(self.dist.size and np.any(self.dist != 0.0))

    @property
    def diagonal_px(self) -> float:
        return float(np.hypot(self.width, self.height))

    def scaled_threshold_px(self, threshold_at_640x480_px: float) -> float:
        """A pixel threshold stated at 640x480, scaled with this image's diagonal."""
        return float(threshold_at_640x480_px) * self.diagonal_px / REFERENCE_DIAGONAL_PX

    @property
    def projection_matrix(self) -> np.ndarray:
        """3x4 `K [R | t]` of the undistorted pinhole, taking homogeneous world points to pixels."""
        return self.K @ self.T_cam_world[:3, :]

    # ----------------------------------------------------------------- projection
    def transform_world_to_cam(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) points in this camera's frame."""
        pts = _as_points(points_world)
        return pts @ self.T_cam_world[:3, :3].T + self.T_cam_world[:3, 3]

    def project(self, points_world: np.ndarray) -> Projection:
        """Project (N, 3) world points to distorted pixels, with in-front and in-image masks."""
        pts_cam = self.transform_world_to_cam(points_world)
        depth = pts_cam[:, 2]
        in_front = depth > self.near_m
        uv = np.full((pts_cam.shape[0], 2), np.nan)
        if np.any(in_front):
            xy = pts_cam[in_front, :2] / depth[in_front, None]
            xy = self._distort_normalized(xy)
            uv[in_front] = xy * [self.K[0, 0], self.K[1, 1]] + [self.K[0, 2], self.K[1, 2]]
            uv[in_front, 0] += self.K[0, 1] * xy[:, 1]
        in_image = in_front & self.contains_pixels(uv)
        return Projection(uv_px=uv, depth_m=depth, in_front=in_front, in_image=in_image)

    def project_points(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 2) pixels (NaN behind the camera)."""
        return self.project(points_world).uv_px

    def contains_pixels(self, uv_px: np.ndarray) -> np.ndarray:
        """(N,) bool: pixel lies inside the image, whose area spans -0.5..W-0.5 and -0.5..H-0.5."""
        uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= -0.5) & (uv[:, 0] <= self.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= self.height - 0.5)
            )

    # ----------------------------------------------------------------- back-projection
    def undistort_pixels(self, uv_px: np.ndarray) -> np.ndarray:
        """(N, 2) distorted pixels -> (N, 2) pixels of the ideal (undistorted) pinhole with the same K."""
        uv = _as_uv(uv_px)
        if not self.has_distortion:
            return uv.copy()
        xy = self._pixels_to_normalized_distorted(uv)
        xy_undist = self._undistort_normalized(xy)
        out = np.empty_like(uv)
        out[:, 0] = self.K[0, 0] * xy_undist[:, 0] + self.K[0, 1] * xy_undist[:, 1] + self.K[0, 2]
        out[:, 1] = self.K[1, 1] * xy_undist[:, 1] + self.K[1, 2]
        return out

    def pixels_to_rays_cam(self, uv_px: np.ndarray) -> np.ndarray:
        """(N, 2) pixels -> (N, 3) unit ray directions in the camera frame (z > 0)."""
        uv = _as_uv(uv_px)
        xy = self._pixels_to_normalized_distorted(uv)
        if self.has_distortion:
            xy = self._undistort_normalized(xy)
        dirs = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)

    def pixels_to_rays_world(self, uv_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) pixels -> (origins_world (N, 3), unit directions_world (N, 3))."""
        dirs_cam = self.pixels_to_rays_cam(uv_px)
        dirs_world = dirs_cam @ self.T_world_cam[:3, :3].T
        origins = np.broadcast_to(self.T_world_cam[:3, 3], dirs_world.shape).copy()
        return origins, dirs_world

    def pixels_at_depth_to_world(self, uv_px: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """(N, 2) pixels with (N,) z-depths in the camera frame -> (N, 3) world points."""
        uv = _as_uv(uv_px)
        z = np.asarray(depth_m, dtype=np.float64).reshape(-1)
        dirs_cam = self.pixels_to_rays_cam(uv)
        pts_cam = dirs_cam / dirs_cam[:, 2:3] * z[:, None]
        return pts_cam @ self.T_world_cam[:3, :3].T + self.T_world_cam[:3, 3]

    # ----------------------------------------------------------------- VLM coordinates
    def pixels_to_yx_1000(self, uv_px: np.ndarray) -> np.ndarray:
        """(N, 2) pixel (column, row) -> (N, 2) VLM [y, x] in 0..1000 for this image size."""
        return pixels_to_yx_1000(uv_px, self.width, self.height)

    def yx_1000_to_pixels(self, yx_1000: np.ndarray) -> np.ndarray:
        """(N, 2) VLM [y, x] in 0..1000 -> (N, 2) pixel (column, row) for this image size."""
        return yx_1000_to_pixels(yx_1000, self.width, self.height)

    # ----------------------------------------------------------------- misc
    def with_pose(self, T_world_cam: np.ndarray) -> "Camera":
        """The same intrinsics at another pose."""
        return Camera(self.name, self.K, self.width, self.height, T_world_cam, self.dist, self.near_m)

    def renamed(self, name: str) -> "Camera":
        return Camera(name, self.K, self.width, self.height, self.T_world_cam, self.dist, self.near_m)

    def __repr__(self) -> str:
        return (
            f"Camera({self.name!r}, {self.width}x{self.height}, fx={self.K[0, 0]:.1f}, fy={self.K[1, 1]:.1f}, "
            f"center_world={np.round(self.center_world, 3).tolist()})"
        )

    # ----------------------------------------------------------------- private
    def _pixels_to_normalized_distorted(self, uv: np.ndarray) -> np.ndarray:
        fx, fy, s, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 1], self.K[0, 2], self.K[1, 2]
        y = (uv[:, 1] - cy) / fy
        x = (uv[:, 0] - cx - s * y) / fx
        return np.stack([x, y], axis=1)

    def _coefficients8(self) -> np.ndarray:
        d = np.zeros(8)
        d[: self.dist.size] = self.dist
        return d

    def _distort_normalized(self, xy: np.ndarray) -> np.ndarray:
        if not self.has_distortion:
            return xy
        k1, k2, p1, p2, k3, k4, k5, k6 = self._coefficients8()
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    def _undistort_normalized(self, xy_distorted: np.ndarray, iterations: int = 30) -> np.ndarray:
        """Invert the distortion by Newton's method with the analytic 2x2 Jacobian (vectorized)."""
        k1, k2, p1, p2, k3, k4, k5, k6 = self._coefficients8()
        target = np.asarray(xy_distorted, dtype=np.float64)
        xy = target.copy()
        for _ in range(iterations):
            x, y = xy[:, 0], xy[:, 1]
            r2 = x * x + y * y
            a = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
            b = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
            radial = a / b
            d_radial = ((k1 + r2 * (2 * k2 + 3 * k3 * r2)) * b - a * (k4 + r2 * (2 * k5 + 3 * k6 * r2))) / (b * b)
            fx = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) - target[:, 0]
            fy = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y - target[:, 1]
            j11 = radial + 2 * x * x * d_radial + 2 * p1 * y + 6 * p2 * x
            j12 = 2 * x * y * d_radial + 2 * p1 * x + 2 * p2 * y
            j21 = 2 * x * y * d_radial + 2 * p1 * x + 2 * p2 * y
            j22 = radial + 2 * y * y * d_radial + 6 * p1 * y + 2 * p2 * x
            det = j11 * j22 - j12 * j21
            det = np.where(np.abs(det) < 1e-12, 1e-12, det)
            dx = (j22 * fx - j12 * fy) / det
            dy = (-j21 * fx + j11 * fy) / det
            xy = xy - np.stack([dx, dy], axis=1)
            if np.max(np.abs(fx)) < 1e-15 and np.max(np.abs(fy)) < 1e-15:
                break
        return xy

def intrinsics_from_vertical_fov(width: int, height: int, vfov_rad: float) -> np.ndarray:
    """3x3 K of square pixels and centred principal point for a vertical field of view (radians)."""
    if not 0.0 < vfov_rad < np.pi:
        raise GeometryError(f"vertical field of view must be in (0, pi) rad, got {vfov_rad}")
    f = 0.5 * height / np.tan(0.5 * vfov_rad)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def T_world_cam_look_at(eye_world: np.ndarray, target_world: np.ndarray, up_world=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4x4 pose of an OpenCV camera at `eye_world` looking at `target_world`, image-up towards `up_world`."""
    eye = np.asarray(eye_world, dtype=np.float64)
    z = np.asarray(target_world, dtype=np.float64) - eye
    norm = np.linalg.norm(z)
    if norm < 1e-12:
        raise GeometryError("look-at target coincides with the eye")
    z /= norm
    up = np.asarray(up_world, dtype=np.float64)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise GeometryError("look-at direction is parallel to the up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def _as_matrix(value: object, shape: tuple[int, int], where: str, field_name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise RigError(f"{where}: field '{field_name}' is not a numeric matrix: {exc}") from None
    if arr.shape != shape:
        raise RigError(f"{where}: field '{field_name}' must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise RigError(f"{where}: field '{field_name}' contains NaN or infinity")
    return arr


def _image_side(value: object, where: str, field_name: str) -> int:
    """An image width or height as an int within MIN_IMAGE_SIDE_PX..MAX_IMAGE_SIDE_PX."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise RigError(f"{where}: field '{field_name}' must be an integer number of pixels, got {value!r}")
    if isinstance(value, (float, np.floating)) and (not np.isfinite(value) or int(value) != value):
        raise RigError(f"{where}: field '{field_name}' must be an integer number of pixels, got {value!r}")
    if not MIN_IMAGE_SIDE_PX <= value <= MAX_IMAGE_SIDE_PX:
        raise RigError(f"{where}: field '{field_name}' must be {MIN_IMAGE_SIDE_PX} to {MAX_IMAGE_SIDE_PX} px, got {_short_number(value)}")
    return int(value)


def _short_number(value: int | float) -> str:
    """`value` in at most a few characters, also for integers too large for a float."""
    if isinstance(value, (int, np.integer)) and abs(int(value)) >= 10**16:
        digits = str(abs(int(value)))
        fraction = digits[1:4].rstrip("0")
        return f"{'-' if value < 0 else ''}{digits[0]}{'.' + fraction if fraction else ''}e+{len(digits) - 1}"
    return f"{value:g}"


def _as_points(points: np.ndarray) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise GeometryError(f"points must have shape (N, 3), got {arr.shape}")
    return arr


def _as_uv(uv_px: np.ndarray) -> np.ndarray:
    arr = np.asarray(uv_px, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 2:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise GeometryError(f"pixels must have shape (N, 2), got {arr.shape}")
    return arr
