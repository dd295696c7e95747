"""The Inspire hand's 6-DoF drive: the robosuite mapping table, the linkage and its simulation."""

import mujoco
import numpy as np
import pytest

from zerodex.sim import hand
from zerodex.sim.assets import robot_assets
from zerodex.sim.errors import SimError
from zerodex.sim.robot import build_robot_only_model

DT = 0.002


@pytest.fixture(scope="module")
def robot_model():
    model, handle = build_robot_only_model(timestep_s=DT)
    return model, handle


@pytest.fixture()
def robot(robot_model):
    model, handle = robot_model
    data = mujoco.MjData(model)
    r = handle.bind(model, data)
    r.reset_home()
    return r


def settle(robot, seconds):
    for _ in range(int(round(seconds / robot.model.opt.timestep))):
        mujoco.mj_step(robot.model, robot.data)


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


def test_normalized_command_maps_to_real_ranges_and_back():
    np.testing.assert_allclose(hand.normalized_to_rad(np.zeros(6)), 0.0)
    np.testing.assert_allclose(hand.normalized_to_rad(np.ones(6)), [1.47, 1.47, 1.47, 1.47, 0.6, 1.308])
    cmd = np.array([0.1, 0.3, 0.5, 0.7, 0.9, 0.25])
    np.testing.assert_allclose(hand.rad_to_normalized(hand.normalized_to_rad(cmd)), cmd, atol=1e-12)


@pytest.mark.parametrize(
    "bad",
    [np.full(6, 1.01), np.full(6, -0.01), np.zeros(5), np.array([0, 0, 0, 0, 0, np.nan])],
)
def test_normalized_command_rejects_bad_values(bad):
    with pytest.raises(SimError, match="hand command"):
        hand.normalized_to_rad(bad)


def test_radian_command_outside_range_names_the_dof():
    with pytest.raises(SimError, match="thumb_bend"):
        hand.check_command_rad(np.array([0, 0, 0, 0, 0.7, 0]))


def test_coupled_angles_stay_inside_the_model_joint_ranges(robot_model):
    model, handle = robot_model
    ranges = {j.robosuite_joint: model.jnt_range[model.joint(handle.prefix + "hand/" + j.robosuite_joint).id]
              for j in hand.HAND_JOINTS}
    for cmd01 in np.linspace(0.0, 1.0, 11):
        angles = hand.coupled_joint_angles(hand.normalized_to_rad(np.full(6, cmd01)))
        for joint in hand.HAND_JOINTS:
            lo, hi = ranges[joint.robosuite_joint]
            q = angles[joint.robosuite_joint]
            # drivers span their whole range; coupled joints keep a margin so limits never engage
            margin = -1e-12 if joint.is_driver else 0.01
            assert lo + margin <= q <= hi - margin, joint.robosuite_joint


def test_model_has_six_hand_actuators_and_six_coupling_constraints(robot_model):
    model, handle = robot_model
    hand_actuators = [model.actuator(i).name for i in range(model.nu) if "/hand/" in model.actuator(i).name]
    assert hand_actuators == [handle.prefix + "hand/" + dof for dof in hand.HAND_DOF_NAMES]
    assert model.neq == 6
    for i in range(model.neq):
        assert model.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT
        coupled = model.joint(model.eq_obj1id[i]).name.removeprefix(handle.prefix + "hand/")
        joint = next(j for j in hand.HAND_JOINTS if j.robosuite_joint == coupled)
        assert model.joint(model.eq_obj2id[i]).name.endswith(joint.driver_joint)
        np.testing.assert_allclose(model.eq_data[i, :5], [joint.offset_rad, joint.gain, 0, 0, 0])


@pytest.mark.parametrize(
    "cmd01",
    [
        np.array([1.0, 0.75, 0.5, 0.25, 0.0, 0.0]),  # fingers at four levels, thumb at rest
        np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0]),  # thumb fully bent and rotated, fingers open
        np.array([0.6, 0.6, 0.6, 0.6, 0.5, 0.3]),  # a partial power grasp without self-contact
    ],
)
def test_commanded_hand_settles_and_coupled_joints_obey_the_linkage(robot, cmd01):
    robot.set_hand_command_normalized(cmd01)
    settle(robot, 1.5)
    target = hand.normalized_to_rad(cmd01)
    assert robot.robot_contacts() == []
    np.testing.assert_allclose(robot.hand_qpos(), target, atol=0.01)
    expected = hand.coupled_joint_angles(robot.hand_qpos())
    measured = robot.hand_joint_qpos()
    for name, q in measured.items():
        assert q == pytest.approx(expected[name], abs=0.005), name


def test_coupling_holds_when_a_distal_segment_is_pushed(robot):
    """A torque on the index's intermediate joint moves the whole finger, as the linkage does."""
    robot.set_hand_command_normalized(np.array([0.5, 0.5, 0.5, 0.5, 0.0, 0.0]))
    settle(robot, 1.0)
    distal_dof = robot.model.jnt_dofadr[robot.model.joint("robot/hand/joint_r_index_distal").id]
    robot.data.qfrc_applied[distal_dof] = -0.1
    settle(robot, 0.5)
    q_index = robot.hand_qpos()[hand.HAND_DOF_NAMES.index("index")]
    assert q_index < hand.normalized_to_rad(np.full(6, 0.5))[3] - 0.005  # the driver yielded
    joints = robot.hand_joint_qpos()
    assert joints["joint_r_index_distal"] == pytest.approx(1.06399 * q_index - 0.04545, abs=0.005)


def test_reset_home_opens_the_hand_consistently(robot):
    robot.set_hand_command_normalized(np.ones(6) * 0.8)
    settle(robot, 0.5)
    robot.reset_home()
    np.testing.assert_allclose(robot.hand_qpos(), 0.0)
    assert robot.hand_joint_qpos()["joint_r_index_distal"] == pytest.approx(-0.04545)


def test_hand_weighs_what_the_real_rh56_weighs(robot):
    mass_kg = robot.model.body_mass[robot.hand_body_ids].sum()
    assert mass_kg == pytest.approx(0.55, abs=1e-6)
    visual = [g for g in robot.hand_geom_ids if robot.model.geom_contype[g] == 0]
    collision = [g for g in robot.hand_geom_ids if robot.model.geom_contype[g] != 0]
    assert len(visual) == len(collision) == 13
    assert all(robot.model.geom_group[g] == 3 for g in collision)  # hidden from default renders
