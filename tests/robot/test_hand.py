"""The Inspire hand's description: the robosuite mapping table, its drivers and the linkage."""

import mujoco
import numpy as np
import pytest

from zerodex.robot import hand
from zerodex.robot.assets import robot_assets
from zerodex.robot.errors import RobotError


def test_table_maps_each_robosuite_joint_and_actuator_exactly_once():
    spec = mujoco.MjSpec.from_file(str(robot_assets().hand_xml))
    xml_joints = {j.name for j in spec.joints}
    xml_actuators = {a.name: a.target for a in spec.actuators}
    table_joints = [j.robosuite_joint for j in hand.HAND_JOINTS]
    assert len(table_joints) == 12 and set(table_joints) == xml_joints
    assert {j.robosuite_actuator for j in hand.HAND_JOINTS} == set(xml_actuators)
    for joint in hand.HAND_JOINTS:
        assert xml_actuators[joint.robosuite_actuator] == joint.robosuite_joint


def test_each_dof_has_one_driver_and_couplings_follow_a_driver_of_the_same_dof():
    drivers = [j for j in hand.HAND_JOINTS if j.is_driver]
    assert [j.dof for j in drivers] == sorted([j.dof for j in drivers], key=hand.HAND_DOF_NAMES.index)
    assert sorted(j.dof for j in drivers) == sorted(hand.HAND_DOF_NAMES)
    by_name = {j.robosuite_joint: j for j in hand.HAND_JOINTS}
    for joint in hand.HAND_JOINTS:
        assert by_name[joint.driver_joint].is_driver
        assert by_name[joint.driver_joint].dof == joint.dof
    assert len(hand.HAND_JOINTS) - len(drivers) == 6


@pytest.mark.parametrize(
    ("robosuite_joint", "driver_rad", "expected_rad"),
    [
        ("joint_r_index_distal", 1.0, 1.06399 - 0.04545),
        ("joint_r_middle_distal", 1.47, 1.06399 * 1.47 - 0.04545),
        ("joint_r_ring_distal", 0.0, -0.04545),
        ("joint_r_pinky_distal", 0.5, 1.06399 * 0.5 - 0.04545),
        ("joint_r_thumb_middle", 0.6, 1.334 * 0.6),
        ("joint_r_thumb_distal", 0.6, 0.667 * 0.6),
        ("joint_r_thumb_proximal_1", 1.308, 1.308),
    ],
)
def test_linkage_matches_the_makers_ratios(robosuite_joint, driver_rad, expected_rad):
    joint = next(j for j in hand.HAND_JOINTS if j.robosuite_joint == robosuite_joint)
    assert joint.follow(driver_rad) == pytest.approx(expected_rad, abs=1e-12)


def test_thumb_roles_are_bend_on_pitch_and_rotation_on_yaw():
    assert hand.driver_joint("thumb_bend").robosuite_joint == "joint_r_thumb_proximal_2"
    assert hand.driver_joint("thumb_rotation").robosuite_joint == "joint_r_thumb_proximal_1"
    assert hand.driver_joint("little").robosuite_joint == "joint_r_pinky_proximal"
    np.testing.assert_allclose(
        hand.driver_ranges_rad(),
        [[0, 1.47], [0, 1.47], [0, 1.47], [0, 1.47], [0, 0.6], [0, 1.308]],
    )


def test_coupled_joint_angles_follow_each_driver():
    cmd = np.array([0.3, 0.6, 0.9, 1.2, 0.5, 1.0])
    angles = hand.coupled_joint_angles(cmd)
    assert len(angles) == 12
    assert angles["joint_r_ring_distal"] == pytest.approx(-0.04545 + 1.06399 * 0.6)
    assert angles["joint_r_thumb_distal"] == pytest.approx(0.667 * 0.5)
    assert angles["joint_r_thumb_proximal_1"] == pytest.approx(1.0)


def test_an_unknown_dof_is_a_robot_error():
    with pytest.raises(RobotError, match="unknown DoF 'pinky'"):
        hand.driver_joint("pinky")
