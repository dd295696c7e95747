"""The robot description: robosuite's arm and hand assembled, coupled and mounted, with no drive."""

import mujoco
import numpy as np
import pytest

from zerodex.robot import mjcf
from zerodex.robot.arm import ARM_JOINT_LIMITS_RAD, ARM_JOINT_NAMES
from zerodex.robot.assets import robot_assets
from zerodex.robot.hand import HAND_JOINTS
from zerodex.robot.mounting import FINGERTIP_SITES, FLANGE_SITE, HAND_PREFIX, PALM_SITE


@pytest.fixture(scope="module")
def model():
    return mjcf.build_robot_description().compile()


def test_the_description_has_no_actuators_cameras_or_gravity_compensation(model):
    assert model.nu == 0 and model.ncam == 0
    assert np.all(model.body_gravcomp == 0.0)


def test_arm_limits_are_robosuites_and_written_into_the_model(model):
    spec = mujoco.MjSpec.from_file(str(robot_assets().arm_xml))
    for name, limits in zip(ARM_JOINT_NAMES, ARM_JOINT_LIMITS_RAD):
        np.testing.assert_allclose(spec.joint(name).range, limits)
        np.testing.assert_allclose(model.joint(name).range, limits)
        assert model.jnt_limited[model.joint(name).id]


def test_each_coupled_joint_follows_its_driver_through_an_equality(model):
    coupled = [j for j in HAND_JOINTS if not j.is_driver]
    assert model.neq == len(coupled) == 6
    for joint in coupled:
        eq = model.equality(HAND_PREFIX + mjcf.COUPLING_PREFIX + joint.linkage_role)
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(eq.obj1id[0])) == HAND_PREFIX + joint.robosuite_joint
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(eq.obj2id[0])) == HAND_PREFIX + joint.driver_joint
        np.testing.assert_allclose(eq.data[:2], [joint.offset_rad, joint.gain])
    for joint in HAND_JOINTS:
        np.testing.assert_allclose(model.joint(HAND_PREFIX + joint.robosuite_joint).range, joint.range_rad)


def test_the_frames_are_sites_of_the_model(model):
    for site in (FLANGE_SITE, PALM_SITE, *FINGERTIP_SITES.values()):
        assert model.site(site).id >= 0


def test_the_hand_weighs_what_the_real_rh56_weighs(model):
    hand_root = model.body(HAND_PREFIX + mjcf.HAND_ROOT_BODY).id
    in_hand = [b for b in range(model.nbody) if _descends(model, b, hand_root)]
    assert model.body_mass[in_hand].sum() == pytest.approx(0.55, abs=1e-6)


def _descends(model, body, root):
    while body > 0 and body != root:
        body = int(model.body_parentid[body])
    return body == root
