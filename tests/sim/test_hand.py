"""The simulated Inspire hand's drive: six servos, coupling constraints that hold under load."""

import mujoco
import numpy as np
import pytest

from zerodex.robot import hand
from zerodex.robot.hand_command import normalized_to_rad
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


def test_coupled_angles_stay_inside_the_model_joint_ranges(robot_model):
    model, handle = robot_model
    ranges = {j.robosuite_joint: model.jnt_range[model.joint(handle.prefix + "hand/" + j.robosuite_joint).id]
              for j in hand.HAND_JOINTS}
    for cmd01 in np.linspace(0.0, 1.0, 11):
        angles = hand.coupled_joint_angles(normalized_to_rad(np.full(6, cmd01)))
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
    target = normalized_to_rad(cmd01)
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
    assert q_index < normalized_to_rad(np.full(6, 0.5))[3] - 0.005  # the driver yielded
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


@pytest.mark.parametrize("bad", [np.full(6, 1.2), np.zeros(5)])
def test_a_bad_hand_command_to_the_simulated_robot_is_a_sim_error(robot, bad):
    with pytest.raises(SimError, match="hand command"):
        robot.set_hand_command_normalized(bad)
    with pytest.raises(SimError, match="hand command"):
        robot.set_hand_command(bad * 10)
