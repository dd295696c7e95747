"""A board bolted in front of the robot's palm, rendered by the rig's cameras at several arm poses:
the registration tests' images, with the truth (T_world_base, T_flange_board) they were made with."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import matrix_to_quat_wxyz
from zerodex.rig.board import BoardSpec, CharucoTarget
from zerodex.robot import ARM_JOINT_NAMES, HOME_QPOS_ARM
from zerodex.robot.mjcf import FLANGE_BODY, build_robot_description
from zerodex.robot.mounting import T_FLANGE_PALM
from zerodex.sim.cameras import add_camera_to_spec
from zerodex.sim.render import Renderer
from tests.rig.board_scene import TABLE_TOP_Z_M, add_board_body, degrade

#: A hand-sized board: 6 x 5 squares of 4 cm (24 x 20 cm).
HAND_BOARD = BoardSpec(squares_x=6, squares_y=5, square_m=0.04, marker_m=0.03, dictionary="DICT_4X4_50")
#: The robot base in the world (the sim's base position, turned by a few degrees so that the truth is not the identity's rotation).
TRUE_T_WORLD_BASE = np.array([
    [math.cos(0.05), -math.sin(0.05), 0.0, -0.40],
    [math.sin(0.05), math.cos(0.05), 0.0, 0.01],
    [0.0, 0.0, 1.0, TABLE_TOP_Z_M],
    [0.0, 0.0, 0.0, 1.0],
])


def true_T_flange_board(spec: BoardSpec = HAND_BOARD, standoff_m: float = 0.04) -> np.ndarray:
    """The board parallel to the palm, `standoff_m` out of it, printed face outwards, centred on the palm."""
    R_palm_board = np.column_stack([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # z into the board = towards the palm
    w, h = spec.size_m
    T_palm_board = np.eye(4)
    T_palm_board[:3, :3] = R_palm_board
    T_palm_board[:3, 3] = np.array([0.03, 0.0, standoff_m]) - R_palm_board @ np.array([w / 2, h / 2, 0.0])
    return T_FLANGE_PALM @ T_palm_board


def arm_scene(rig: Rig, target: CharucoTarget, T_world_base: np.ndarray, T_flange_board: np.ndarray) -> tuple[mujoco.MjModel, np.ndarray]:
    """(model, qpos addresses of the arm joints): table, robot, the board on the flange, cameras."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = max(c.width for c in rig)
    spec.visual.global_.offheight = max(c.height for c in rig)
    table = spec.worldbody.add_geom()
    table.type = mujoco.mjtGeom.mjGEOM_BOX
    table.size, table.pos, table.rgba = [0.6, 0.45, 0.02], [0.0, 0.0, TABLE_TOP_Z_M - 0.02], [0.45, 0.4, 0.35, 1.0]
    robot = build_robot_description()
    add_board_body(robot, target, parent=robot.body(FLANGE_BODY), name="hand_board", mocap=False,
                   pos=T_flange_board[:3, 3], quat_wxyz=matrix_to_quat_wxyz(T_flange_board[:3, :3]))
    spec.option.integrator = robot.option.integrator
    frame = spec.worldbody.add_frame(pos=T_world_base[:3, 3], quat=matrix_to_quat_wxyz(T_world_base[:3, :3]))
    frame.attach_body(robot.body("base"), "robot/", "")
    for cam in rig:
        add_camera_to_spec(spec, cam)
    light = spec.worldbody.add_light()
    light.pos, light.dir = [0.3, 0.2, 2.5], [0.0, 0.0, -1.0]
    model = spec.compile()
    qadr = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "robot/" + j)] for j in ARM_JOINT_NAMES])
    return model, qadr


def arm_poses(n: int, seed: int, T_world_base: np.ndarray, T_flange_board: np.ndarray, rig: Rig, min_cameras: int = 2) -> np.ndarray:
    """(n, 7) joint angles around home where the board faces at least `min_cameras` cameras, its
    centre 15 cm or more above the table and inside their images (checked geometrically)."""
    from zerodex.rig.hand_eye import T_base_flange

    rng = np.random.default_rng(seed)
    home = np.array(HOME_QPOS_ARM)
    w, h = HAND_BOARD.size_m
    out = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 5000:
            raise RuntimeError("no arm poses found")
        q = home + rng.uniform(-1.0, 1.0, 7) * np.array([0.6, 0.4, 0.6, 0.5, 1.2, 0.6, 1.5])
        T = T_world_base @ T_base_flange(q) @ T_flange_board
        centre = T[:3, :3] @ np.array([w / 2, h / 2, 0.0]) + T[:3, 3]
        if centre[2] < TABLE_TOP_Z_M + 0.15:
            continue
        corners = np.array([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0]]) @ T[:3, :3].T + T[:3, 3]
        out_normal = -T[:3, 2]
        seen = 0
        for cam in rig:
            to_cam = cam.center_world - centre
            cos = out_normal @ to_cam / np.linalg.norm(to_cam)
            if cos > math.cos(math.radians(55)) and cam.project(corners).in_image.all():
                seen += 1
        if seen >= min_cameras:
            out.append(q)
    return np.array(out)


def render_arm_images(rig: Rig, q_arm: np.ndarray, T_world_base: np.ndarray, T_flange_board: np.ndarray,
                      blur_sigma_px: float = 0.0, noise_sigma: float = 0.0, seed: int = 0) -> dict[str, dict[str, np.ndarray]]:
    """pose name ('a00', ...) -> camera -> (H, W, 3) uint8."""
    target = CharucoTarget.from_spec(HAND_BOARD)
    model, qadr = arm_scene(rig, target, T_world_base, T_flange_board)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, np.ndarray]] = {}
    with Renderer(model, rig.cameras[0].width, rig.cameras[0].height) as renderer:
        for i, q in enumerate(q_arm):
            data.qpos[:] = 0.0
            data.qpos[qadr] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            name = f"a{i:02d}"
            out[name] = {cam.name: degrade(renderer.render(data, cam.name, depth=False).rgb, blur_sigma_px, noise_sigma, rng) for cam in rig}
    return out
