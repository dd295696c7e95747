"""Robot-to-world registration: the robot base in the world frame, from a board bolted to (or held
by) the hand, seen by the calibrated rig at several arm poses.

Per arm pose: the flange pose from the joint angles (forward kinematics of the robot description,
`T_base_flange`) and the board pose in the world from every camera that sees it (`T_world_board`).
The unknowns `T_world_base` and `T_flange_board` satisfy T_world_board = T_world_base @
T_base_flange @ T_flange_board at every pose: `cv2.calibrateRobotWorldHandEye` gives a first
solution, then a least-squares refinement on the corners' pixels in every camera gives the answer.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import invert
from zerodex.rig.board import BoardDetection, CharucoTarget
from zerodex.rig.errors import RigCalibrationError

#: Fewest arm poses a registration takes (the problem needs rotations about two axes at least).
MIN_ARM_POSES = 3


@dataclass(frozen=True, eq=False)
class Registration:
    """T_world_base (4x4): the robot base in the world; T_flange_board (4x4): the board on the
    flange; the corners' reprojection RMS (px) over every camera and pose, and per pose."""

    T_world_base: np.ndarray
    T_flange_board: np.ndarray
    rms_px: float
    rms_px_per_pose: tuple[float, ...]
    poses_used: tuple[str, ...]
    corners: int

    def to_dict(self) -> dict:
        return {
            "format": "zerodex-robot-registration",
            "version": 1,
            "T_world_base": self.T_world_base.tolist(),
            "T_flange_board": self.T_flange_board.tolist(),
            "rms_px": self.rms_px,
            "rms_px_per_pose": dict(zip(self.poses_used, self.rms_px_per_pose)),
            "corners": self.corners,
        }


@lru_cache(maxsize=1)
def _arm_model():
    import mujoco

    from zerodex.robot.arm import ARM_JOINT_NAMES, BASE_BODY
    from zerodex.robot.mjcf import arm_description
    from zerodex.robot.mounting import FLANGE_SITE

    model = arm_description().compile()
    qadr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in ARM_JOINT_NAMES]
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, FLANGE_SITE)
    return model, np.array(qadr), base, site


def T_base_flange(q_arm_rad: np.ndarray) -> np.ndarray:
    """4x4 flange pose in the base frame for (7,) joint angles (or (P, 4, 4) for (P, 7)), by MuJoCo's
    forward kinematics of the robot description's arm."""
    import mujoco

    q = np.asarray(q_arm_rad, dtype=np.float64)
    single = q.ndim == 1
    q = q.reshape(-1, 7) if q.size % 7 == 0 and q.size else None
    if q is None or not np.all(np.isfinite(q)):
        raise RigCalibrationError(f"arm joint angles must be finite (P, 7) radians, got shape {np.shape(q_arm_rad)}")
    model, qadr, base, site = _arm_model()
    data = mujoco.MjData(model)
    out = np.zeros((len(q), 4, 4))
    for i, qi in enumerate(q):
        data.qpos[qadr] = qi
        mujoco.mj_kinematics(model, data)
        T_w_base = np.eye(4)
        T_w_base[:3, :3] = data.xmat[base].reshape(3, 3)
        T_w_base[:3, 3] = data.xpos[base]
        T_w_site = np.eye(4)
        T_w_site[:3, :3] = data.site_xmat[site].reshape(3, 3)
        T_w_site[:3, 3] = data.site_xpos[site]
        out[i] = invert(T_w_base) @ T_w_site
    return out[0] if single else out


def board_pose_in_world(rig: Rig, detections: dict[str, BoardDetection], target: CharucoTarget) -> tuple[np.ndarray, float]:
    """T_world_board (4x4) from the board's corners in every camera that sees it (fixed, calibrated
    cameras), and the RMS (px): single-camera PnP from the camera with the most corners, then a joint
    refinement over all of them."""
    import cv2

    if not detections:
        raise RigCalibrationError("board pose: no camera sees the board")
    best = max(detections, key=lambda c: len(detections[c]))
    cam = rig[best]
    det = detections[best]
    obj = target.corners_board_m[det.ids]
    ok, rvec, tvec = cv2.solvePnP(obj, det.uv_px, cam.K, cam.dist if cam.dist.size else None, flags=cv2.SOLVEPNP_IPPE)
    T_cam_board = np.eye(4)
    T_cam_board[:3, :3] = cv2.Rodrigues(rvec)[0]
    T_cam_board[:3, 3] = tvec.reshape(3)
    T0 = cam.T_world_cam @ T_cam_board
    items = [(rig[c], target.corners_board_m[d.ids], d.uv_px) for c, d in detections.items()]

    def residuals(x):
        T = _vec_to_T(x)
        return np.concatenate([(c.project_points(pts @ T[:3, :3].T + T[:3, 3]) - uv).ravel() for c, pts, uv in items])

    sol = least_squares(residuals, _T_to_vec(T0), method="lm")
    r = sol.fun.reshape(-1, 2)
    return _vec_to_T(sol.x), float(np.sqrt(np.mean(np.sum(r * r, axis=1))))


def register_robot(
    rig: Rig,
    target: CharucoTarget,
    q_arm_rad: dict[str, np.ndarray],
    detections: dict[str, dict[str, BoardDetection]],
    min_cameras: int = 1,
) -> Registration:
    """The robot base in the world from arm poses (pose name -> (7,) joint angles) and the board's
    detections at each (pose name -> camera -> BoardDetection). Poses seen by fewer than
    `min_cameras` cameras are left out."""
    import cv2

    names = [n for n in q_arm_rad if len(detections.get(n, {})) >= min_cameras]
    if len(names) < MIN_ARM_POSES:
        raise RigCalibrationError(f"registration: the board was seen at {len(names)} arm pose(s); at least {MIN_ARM_POSES} are needed (15 recommended)")
    T_bf = {n: T_base_flange(q_arm_rad[n]) for n in names}
    T_wb = {n: board_pose_in_world(rig, detections[n], target)[0] for n in names}
    # OpenCV's AX = ZB: "world" = our world, "camera" = the board (rigid on the gripper), "gripper" = the flange
    R_w2c = [invert(T_wb[n])[:3, :3] for n in names]
    t_w2c = [invert(T_wb[n])[:3, 3].reshape(3, 1) for n in names]
    R_b2g = [invert(T_bf[n])[:3, :3] for n in names]
    t_b2g = [invert(T_bf[n])[:3, 3].reshape(3, 1) for n in names]
    R_b2w, t_b2w, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(R_w2c, t_w2c, R_b2g, t_b2g)
    T_world_base = np.eye(4)
    T_world_base[:3, :3], T_world_base[:3, 3] = R_b2w, np.asarray(t_b2w).reshape(3)
    T_board_flange = np.eye(4)
    T_board_flange[:3, :3], T_board_flange[:3, 3] = R_g2c, np.asarray(t_g2c).reshape(3)
    T_flange_board = invert(T_board_flange)

    items = [(n, rig[c], target.corners_board_m[d.ids], d.uv_px) for n in names for c, d in detections[n].items()]

    def residuals(x):
        T_w_base, T_f_board = _vec_to_T(x[:6]), _vec_to_T(x[6:])
        out = []
        for n, cam, pts, uv in items:
            T = T_w_base @ T_bf[n] @ T_f_board
            out.append((cam.project_points(pts @ T[:3, :3].T + T[:3, 3]) - uv).ravel())
        return np.concatenate(out)

    sol = least_squares(residuals, np.concatenate([_T_to_vec(T_world_base), _T_to_vec(T_flange_board)]),
                        method="trf", loss="huber", f_scale=1.0, x_scale="jac")
    r = residuals(sol.x).reshape(-1, 2)
    sizes = [len(uv) for _, _, _, uv in items]
    pose_of_point = np.repeat([names.index(n) for n, _, _, _ in items], sizes)
    per_pose = tuple(float(np.sqrt(np.mean(np.sum(r[pose_of_point == i] ** 2, axis=1)))) for i in range(len(names)))
    return Registration(_vec_to_T(sol.x[:6]), _vec_to_T(sol.x[6:]), float(np.sqrt(np.mean(np.sum(r * r, axis=1)))), per_pose,
                        tuple(names), int(len(r)))


def _T_to_vec(T: np.ndarray) -> np.ndarray:
    return np.concatenate([Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]])


def _vec_to_T(x: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(x[:3]).as_matrix()
    T[:3, 3] = x[3:6]
    return T
