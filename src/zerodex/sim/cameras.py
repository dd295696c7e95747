"""Simulated cameras: the one place where MuJoCo's camera convention meets OpenCV's, and the default rig.

MuJoCo cameras look along their -z axis with +y up and +x right; ZeroDex cameras are OpenCV cameras
(x right, y down, z forward). The two frames differ by a rotation of pi about x:
R_mjcam_cvcam = diag(1, -1, -1). Intrinsics: a MuJoCo camera with vertical field of view `fovy`
rendered at W x H has square pixels, f = (H / 2) / tan(fovy / 2) and its principal point at the image
centre, (W - 1) / 2, (H - 1) / 2 in pixel-centre coordinates (pixel (0, 0) is centred at u = v = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.rig import Rig, StereoPair
from zerodex.geometry.se3 import matrix_to_quat_wxyz, nearest_rotation
from zerodex.sim.errors import SimError

#: Rotation taking OpenCV-camera coordinates to MuJoCo-camera coordinates (and back: it is its own inverse).
R_MJCAM_CVCAM = np.diag([1.0, -1.0, -1.0])

#: Default image size and vertical field of view of the simulated rig.
DEFAULT_WIDTH = 640
DEFAULT_HEIGHT = 480
DEFAULT_VFOV_DEG = 60.0
#: Horizontal baseline of the default stereo pair, metres.
DEFAULT_STEREO_BASELINE_M = 0.10

#: Centre of the workspace the default cameras look at (world frame, metres): 5 cm above the middle
#: of the table region where scenarios place objects. Its x, y must agree with
#: `zerodex.sim.world.WORKSPACE_CENTER_WORLD` (which lies on the table top).
DEFAULT_LOOK_AT_WORLD = (0.05, 0.0, 0.80)


@dataclass(frozen=True)
class CameraMount:
    """Where a default camera sits: its eye and look-at target in the world (metres)."""

    name: str
    eye_world: tuple[float, float, float]
    target_world: tuple[float, float, float]


def T_world_mjcam_from_T_world_cam(T_world_cam: np.ndarray) -> np.ndarray:
    """4x4 pose of the MuJoCo camera frame from the 4x4 pose of the OpenCV camera frame."""
    T = np.array(T_world_cam, dtype=np.float64)
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ R_MJCAM_CVCAM
    return out


def T_world_cam_from_T_world_mjcam(T_world_mjcam: np.ndarray) -> np.ndarray:
    """4x4 pose of the OpenCV camera frame from the 4x4 pose of the MuJoCo camera frame."""
    T = np.array(T_world_mjcam, dtype=np.float64)
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ R_MJCAM_CVCAM
    return out


def mujoco_pose_from_camera(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(pos (3,), quat_wxyz (4,)) of a world-attached MuJoCo camera equivalent to `camera`'s pose."""
    T = T_world_mjcam_from_T_world_cam(camera.T_world_cam)
    return T[:3, 3].copy(), matrix_to_quat_wxyz(T[:3, :3])


def fovy_deg_from_camera(camera: Camera, tolerance_px: float = 1e-3) -> float:
    """MuJoCo `fovy` (degrees) reproducing `camera`'s K; raises SimError if K is not a MuJoCo pinhole.

    MuJoCo's `fovy` cameras have square pixels, no skew, a centred principal point and no distortion.
    """
    K = camera.K
    where = f"camera '{camera.name}'"
    if camera.has_distortion:
        raise SimError(f"{where}: MuJoCo cannot render lens distortion (dist = {camera.dist.tolist()})")
    if abs(K[0, 0] - K[1, 1]) > tolerance_px or abs(K[0, 1]) > tolerance_px:
        raise SimError(f"{where}: MuJoCo fovy cameras need square pixels and no skew, got K = {K.tolist()}")
    cx, cy = (camera.width - 1) / 2.0, (camera.height - 1) / 2.0
    if abs(K[0, 2] - cx) > tolerance_px or abs(K[1, 2] - cy) > tolerance_px:
        raise SimError(
            f"{where}: MuJoCo fovy cameras need the principal point at the image centre ({cx}, {cy}), "
            f"got ({K[0, 2]}, {K[1, 2]})"
        )
    return float(np.degrees(2.0 * np.arctan(0.5 * camera.height / K[1, 1])))


def add_camera_to_spec(spec: mujoco.MjSpec, camera: Camera) -> mujoco.MjsCamera:
    """Add a fixed world camera to `spec` that renders exactly what `camera` (OpenCV) sees."""
    pos, quat_wxyz = mujoco_pose_from_camera(camera)
    mj_cam = spec.worldbody.add_camera()
    mj_cam.name = camera.name
    mj_cam.pos = pos
    mj_cam.quat = quat_wxyz
    mj_cam.fovy = fovy_deg_from_camera(camera)
    return mj_cam


def camera_from_mujoco(model: mujoco.MjModel, data: mujoco.MjData, name: str, width: int, height: int) -> Camera:
    """The OpenCV `Camera` of MuJoCo camera `name` as posed in `data` (after mj_forward), at W x H."""
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam_id < 0:
        raise SimError(f"model has no camera named '{name}'")
    if model.cam_sensorsize[cam_id].any():
        raise SimError(f"camera '{name}': sensor-size intrinsics are not supported; use fovy cameras")
    T_world_mjcam = np.eye(4)
    T_world_mjcam[:3, :3] = data.cam_xmat[cam_id].reshape(3, 3)
    T_world_mjcam[:3, 3] = data.cam_xpos[cam_id]
    T_world_cam = T_world_cam_from_T_world_mjcam(T_world_mjcam)
    T_world_cam[:3, :3] = nearest_rotation(T_world_cam[:3, :3])
    K = intrinsics_from_vertical_fov(width, height, np.radians(float(model.cam_fovy[cam_id])))
    return Camera(name, K, width, height, T_world_cam)


def default_camera_mounts(
    n_cameras: int = 5,
    look_at_world: tuple[float, float, float] = DEFAULT_LOOK_AT_WORLD,
    stereo_baseline_m: float = DEFAULT_STEREO_BASELINE_M,
) -> tuple[tuple[CameraMount, ...], tuple[StereoPair, ...]]:
    """The default camera placements around the workspace, and the stereo pair among them.

    Order of preference (the first `n_cameras`, 1 to 6, are used): a horizontal stereo pair facing
    the robot across the table (`front_left`, `front_right`, parallel optical axes, `stereo_baseline_m`
    apart), `left` and `right` side views, `back` over the robot's shoulder, `top` above the table.
    Every camera is 0.6 to 1.5 m from `look_at_world`.
    """
    if not 1 <= n_cameras <= 6:
        raise SimError(f"n_cameras must be 1 to 6, got {n_cameras}")
    c = np.asarray(look_at_world, dtype=np.float64)
    stereo_mid = c + np.array([0.72, 0.0, 0.48])
    T_mid = T_world_cam_look_at(stereo_mid, c)
    half = 0.5 * stereo_baseline_m * T_mid[:3, 0]  # camera +x (image right) in the world
    # Both stereo cameras keep the midpoint's orientation, so the pair is rectified by construction.
    left_eye, right_eye = stereo_mid - half, stereo_mid + half
    mounts = [
        CameraMount("front_left", _t3(left_eye), _t3(left_eye + (c - stereo_mid))),
        CameraMount("front_right", _t3(right_eye), _t3(right_eye + (c - stereo_mid))),
        CameraMount("left", _t3(c + [0.12, 0.72, 0.42]), _t3(c)),
        CameraMount("right", _t3(c + [0.05, -0.72, 0.48]), _t3(c)),
        CameraMount("back", _t3(c + [-0.52, 0.58, 0.62]), _t3(c + [0.08, -0.02, -0.02])),
        CameraMount("top", _t3(c + [0.28, 0.04, 0.80]), _t3(c + [0.02, 0.0, -0.02])),
    ]
    chosen = tuple(mounts[:n_cameras])
    pairs = (StereoPair("front_left", "front_right"),) if n_cameras >= 2 else ()
    return chosen, pairs


def default_rig(
    n_cameras: int = 5,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    vfov_deg: float = DEFAULT_VFOV_DEG,
    look_at_world: tuple[float, float, float] = DEFAULT_LOOK_AT_WORLD,
) -> Rig:
    """The default simulated rig as a `geometry.Rig` (OpenCV convention), with its stereo pair."""
    mounts, pairs = default_camera_mounts(n_cameras, look_at_world)
    K = intrinsics_from_vertical_fov(width, height, np.radians(vfov_deg))
    cameras = tuple(
        Camera(m.name, K, width, height, T_world_cam_look_at(np.array(m.eye_world), np.array(m.target_world)))
        for m in mounts
    )
    return Rig(cameras, pairs, source="<sim default rig>")


def _t3(v: np.ndarray) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64)
    return (float(a[0]), float(a[1]), float(a[2]))
