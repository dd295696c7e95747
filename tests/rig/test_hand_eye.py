"""Robot-to-world registration: forward kinematics, exact synthetic poses, and rendered boards."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from zerodex.rig.board import BoardDetection, CharucoTarget
from zerodex.rig.errors import RigCalibrationError
from zerodex.rig.hand_eye import T_base_flange, register_robot
from zerodex.robot import HOME_QPOS_ARM
from tests.rig.arm_scene import HAND_BOARD, TRUE_T_WORLD_BASE, arm_poses, render_arm_images, true_T_flange_board
from tests.rig.board_scene import sim_rig


def _angle_deg(R1, R2):
    return float(np.degrees(Rotation.from_matrix(R1.T @ R2).magnitude()))


def test_forward_kinematics_agrees_with_the_simulated_robot():
    import mujoco

    from zerodex.sim.robot import build_robot_only_model

    model, handle = build_robot_only_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(100)
    for _ in range(3):
        q = np.array(HOME_QPOS_ARM) + rng.uniform(-0.5, 0.5, 7)
        for i, name in enumerate(f"joint{k}" for k in range(1, 8)):
            data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, handle.prefix + name)]] = q[i]
        mujoco.mj_kinematics(model, data)
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, handle.prefix + "flange")
        T_world_flange = np.eye(4)
        T_world_flange[:3, :3] = data.site_xmat[site].reshape(3, 3)
        T_world_flange[:3, 3] = data.site_xpos[site]
        assert np.allclose(handle.T_world_base @ T_base_flange(q), T_world_flange, atol=1e-9)


def test_exact_detections_give_the_exact_base():
    rig = sim_rig(("front_left", "front_right", "left"), 1280, 960)
    target = CharucoTarget.from_spec(HAND_BOARD)
    T_fb = true_T_flange_board()
    qs = arm_poses(8, 100, TRUE_T_WORLD_BASE, T_fb, rig)
    dets = {}
    for i, q in enumerate(qs):
        T = TRUE_T_WORLD_BASE @ T_base_flange(q) @ T_fb
        pts = target.corners_board_m @ T[:3, :3].T + T[:3, 3]
        dets[f"a{i}"] = {c.name: BoardDetection(np.arange(target.n_corners), c.project_points(pts)) for c in rig}
    reg = register_robot(rig, target, {f"a{i}": q for i, q in enumerate(qs)}, dets)
    assert np.allclose(reg.T_world_base, TRUE_T_WORLD_BASE, atol=1e-6)
    assert np.allclose(reg.T_flange_board, T_fb, atol=1e-6) and reg.rms_px < 1e-4


def test_too_few_poses_is_a_typed_error():
    rig = sim_rig(("front_left",), 640, 480)
    with pytest.raises(RigCalibrationError, match="at least 3"):
        register_robot(rig, CharucoTarget.from_spec(HAND_BOARD), {"a": np.zeros(7)}, {"a": {}})


@pytest.mark.slow
def test_rendered_board_on_the_hand_at_15_poses_with_noise_meets_the_goals():
    rig = sim_rig(("front_left", "front_right", "left"), 960, 720)
    target = CharucoTarget.from_spec(HAND_BOARD)
    T_fb = true_T_flange_board()
    qs = arm_poses(15, 101, TRUE_T_WORLD_BASE, T_fb, rig)
    images = render_arm_images(rig, qs, TRUE_T_WORLD_BASE, T_fb, blur_sigma_px=0.8, noise_sigma=2.0, seed=101)
    rng = np.random.default_rng(101)
    dets = {}
    for pose, cams in images.items():
        for cam, img in cams.items():
            d = target.detect(img)
            if d is not None:
                dets.setdefault(pose, {})[cam] = BoardDetection(d.ids, d.uv_px + rng.normal(0, 0.5, d.uv_px.shape), d.markers)
    reg = register_robot(rig, target, {f"a{i:02d}": q for i, q in enumerate(qs)}, dets)
    assert len(reg.poses_used) == 15
    assert np.linalg.norm(reg.T_world_base[:3, 3] - TRUE_T_WORLD_BASE[:3, 3]) < 0.005
    assert _angle_deg(reg.T_world_base[:3, :3], TRUE_T_WORLD_BASE[:3, :3]) < 0.5
