"""MuJoCo <-> OpenCV camera conversion and the default rig."""

import mujoco
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.sim.cameras import (
    R_MJCAM_CVCAM,
    T_world_cam_from_T_world_mjcam,
    T_world_mjcam_from_T_world_cam,
    add_camera_to_spec,
    camera_from_mujoco,
    default_rig,
    fovy_deg_from_camera,
    mujoco_pose_from_camera,
)
from zerodex.sim.errors import SimError

coords = st.floats(-2.0, 2.0, allow_nan=False)


def _look_at_camera(eye, target, name="cam", w=160, h=120, vfov_deg=55.0):
    K = intrinsics_from_vertical_fov(w, h, np.radians(vfov_deg))
    return Camera(name, K, w, h, T_world_cam_look_at(np.array(eye), np.array(target)))


@given(st.tuples(coords, coords, coords), st.tuples(coords, coords, coords))
def test_convention_round_trip_returns_the_opencv_pose(eye, target):
    eye, target = np.array(eye), np.array(target) + [0.0, 0.0, -3.0]
    assume(np.linalg.norm((target - eye)[:2]) > 1e-3)  # look-at needs a direction not parallel to up
    T_world_cam = T_world_cam_look_at(eye, target)
    T_world_mjcam = T_world_mjcam_from_T_world_cam(T_world_cam)
    assert np.allclose(T_world_cam_from_T_world_mjcam(T_world_mjcam), T_world_cam, atol=1e-12)
    # MuJoCo looks along its -z, with +y up (= OpenCV -y) and the same +x.
    forward = (target - eye) / np.linalg.norm(target - eye)
    assert np.allclose(-T_world_mjcam[:3, 2], forward, atol=1e-9)
    assert np.allclose(T_world_mjcam[:3, 1], -T_world_cam[:3, 1], atol=1e-12)
    assert np.allclose(T_world_mjcam[:3, 0], T_world_cam[:3, 0], atol=1e-12)


def test_point_in_front_has_negative_mujoco_z_and_positive_opencv_z():
    cam = _look_at_camera([1.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    p_world = np.array([0.1, 0.05, 0.0])
    p_cv = cam.transform_world_to_cam(p_world)[0]
    T_mj = T_world_mjcam_from_T_world_cam(cam.T_world_cam)
    p_mj = T_mj[:3, :3].T @ (p_world - T_mj[:3, 3])
    assert p_cv[2] > 0 and p_mj[2] < 0
    assert np.allclose(p_mj, R_MJCAM_CVCAM @ p_cv)


def test_camera_added_to_a_spec_reads_back_identically():
    cam = _look_at_camera([0.7, -0.4, 1.2], [0.0, 0.1, 0.7], name="probe")
    spec = mujoco.MjSpec()
    add_camera_to_spec(spec, cam)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    back = camera_from_mujoco(model, data, "probe", cam.width, cam.height)
    assert np.allclose(back.T_world_cam, cam.T_world_cam, atol=1e-6)
    assert np.allclose(back.K, cam.K, atol=1e-6)
    pos, quat = mujoco_pose_from_camera(cam)
    assert np.allclose(model.cam_pos[0], pos) and np.isclose(abs(np.dot(model.cam_quat[0], quat)), 1.0)


def test_fovy_rejects_cameras_mujoco_cannot_render():
    cam = _look_at_camera([1.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    assert fovy_deg_from_camera(cam) == pytest.approx(55.0)
    K = cam.K.copy()
    K[0, 2] += 5.0
    with pytest.raises(SimError, match="principal point"):
        fovy_deg_from_camera(Camera("off", K, cam.width, cam.height, cam.T_world_cam))
    with pytest.raises(SimError, match="distortion"):
        fovy_deg_from_camera(Camera("dist", cam.K, cam.width, cam.height, cam.T_world_cam, dist=[0.1, 0, 0, 0]))
    K2 = cam.K.copy()
    K2[0, 0] *= 1.1
    with pytest.raises(SimError, match="square pixels"):
        fovy_deg_from_camera(Camera("rect", K2, cam.width, cam.height, cam.T_world_cam))


def test_default_rig_has_five_cameras_around_the_workspace_with_a_stereo_pair():
    rig = default_rig()
    assert len(rig) == 5
    centre = np.array([0.05, 0.0, 0.80])
    for cam in rig:
        assert (cam.width, cam.height) == (640, 480)
        vfov = 2 * np.degrees(np.arctan(0.5 * cam.height / cam.K[1, 1]))
        assert vfov == pytest.approx(60.0)
        assert 0.6 <= np.linalg.norm(cam.center_world - centre) <= 1.5
        # the workspace centre is in view
        assert cam.project(centre[None]).in_image[0]
    (pair,) = rig.stereo_pairs
    left, right = rig[pair.left], rig[pair.right]
    baseline = right.center_world - left.center_world
    assert np.linalg.norm(baseline) == pytest.approx(0.10, abs=1e-9)
    assert np.allclose(left.T_world_cam[:3, :3], right.T_world_cam[:3, :3])  # rectified: parallel axes
    # the baseline lies along the left camera's +x (image right)
    assert np.allclose(baseline / np.linalg.norm(baseline), left.T_world_cam[:3, 0])
    assert abs(baseline[2]) < 1e-9  # horizontal


def test_default_rig_sizes_and_counts():
    rig = default_rig(n_cameras=6, width=160, height=120)
    assert len(rig) == 6 and rig.cameras[0].width == 160
    assert len(default_rig(n_cameras=1).stereo_pairs) == 0
    with pytest.raises(SimError, match="n_cameras"):
        default_rig(n_cameras=7)


def test_default_cameras_aim_just_above_the_workspace_centre():
    from zerodex.sim.cameras import DEFAULT_LOOK_AT_WORLD
    from zerodex.sim.world import TABLE_TOP_Z_M, WORKSPACE_CENTER_WORLD

    assert DEFAULT_LOOK_AT_WORLD[:2] == WORKSPACE_CENTER_WORLD[:2]
    assert 0.0 < DEFAULT_LOOK_AT_WORLD[2] - TABLE_TOP_Z_M <= 0.1
