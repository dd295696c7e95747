"""The flange-to-palm mount: the constant transform agrees with the assembled model in every pose."""

import mujoco
import numpy as np

from zerodex.geometry.se3 import invert, rigid_transform
from zerodex.robot import mjcf
from zerodex.robot.mounting import FLANGE_SITE, PALM_SITE, T_FLANGE_PALM


def _site_pose(data, site_id):
    T = np.eye(4)
    T[:3, :3] = data.site_xmat[site_id].reshape(3, 3)
    T[:3, 3] = data.site_xpos[site_id]
    return T


def test_T_flange_palm_matches_the_model_in_random_arm_poses():
    model = mjcf.build_robot_description().compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    flange, palm = model.site(FLANGE_SITE).id, model.site(PALM_SITE).id
    arm = [model.joint(f"joint{i}").qposadr[0] for i in range(1, 8)]
    for _ in range(5):
        data.qpos[arm] = rng.uniform(-1.0, 1.0, 7)
        mujoco.mj_forward(model, data)
        T_flange_palm = invert(_site_pose(data, flange)) @ _site_pose(data, palm)
        np.testing.assert_allclose(T_flange_palm, T_FLANGE_PALM, atol=1e-9)


def test_the_palm_approach_axis_is_perpendicular_to_the_fingers_along_the_flange_axis():
    rigid_transform(T_FLANGE_PALM)
    x_palm_in_flange = T_FLANGE_PALM[:3, 0]  # towards the fingertips
    np.testing.assert_allclose(x_palm_in_flange, [0.0, 0.0, 1.0], atol=1e-12)
    assert abs(T_FLANGE_PALM[:3, 2] @ [0.0, 0.0, 1.0]) < 1e-12
