"""The xArm7 + Inspire robot: assembly, welded base, home pose, limits and arm tracking."""

import mujoco
import numpy as np
import pytest

from zerodex.robot.arm import HOME_QPOS_ARM
from zerodex.sim import robot as robot_mod
from zerodex.sim.errors import SimError
from zerodex.sim.robot import Robot, add_robot, build_robot_only_model

DT = 0.002
# A second arm pose, inside the limits and collision-free, moved to from home in the tracking test.
OTHER_QPOS_ARM = np.array(HOME_QPOS_ARM) + np.array([0.8, 0.4, -0.5, 0.6, 0.7, -0.5, 1.0])


def T_from(rotz_rad: float, pos) -> np.ndarray:
    c, s = np.cos(rotz_rad), np.sin(rotz_rad)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = pos
    return T


@pytest.fixture(scope="module")
def robot_model():
    return build_robot_only_model(timestep_s=DT)


@pytest.fixture()
def robot(robot_model):
    model, handle = robot_model
    r = handle.bind(model, mujoco.MjData(model))
    r.reset_home()
    return r


def min_jerk(q0, q1, duration_s, t_s):
    s = np.clip(t_s / duration_s, 0.0, 1.0)
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_s
    return q0 + (q1 - q0) * p, (q1 - q0) * dp


def track(robot, q1, duration_s, hold_s, feed_velocity):
    """Follow a min-jerk path from the current pose to q1; return (during, final) |error| arrays."""
    q0 = robot.arm_qpos()
    n_move = int(round(duration_s / DT))
    errors = []
    for k in range(n_move + int(round(hold_s / DT))):
        q_ref, qdot_ref = min_jerk(q0, q1, duration_s, k * DT)
        robot.set_arm_targets(q_ref, qdot_ref if feed_velocity else None)
        mujoco.mj_step(robot.model, robot.data)
        q_ref_after_step, _ = min_jerk(q0, q1, duration_s, (k + 1) * DT)
        errors.append(np.abs(robot.arm_qpos() - q_ref_after_step))
    errors = np.array(errors)
    return errors[:n_move], errors[-1]


def test_model_has_seven_arm_servos_and_six_hand_actuators_only(robot_model):
    model, handle = robot_model
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names[:7] == [f"robot/joint{i}" for i in range(1, 8)]
    assert len(names) == 13
    assert all(model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_AFFINE for i in range(7))
    assert model.ncam == 0  # robosuite's robotview and eye_in_hand cameras are removed


def test_joint_ranges_are_radians_even_in_a_degree_world(robot_model):
    model, _ = robot_model
    assert mujoco.MjSpec().compiler.degree  # the world spec declares degrees by default
    np.testing.assert_allclose(model.joint("robot/joint2").range, [-2.059, 2.0944])
    np.testing.assert_allclose(model.joint("robot/joint4").range, [-0.19198, 3.927])
    np.testing.assert_allclose(model.joint("robot/hand/joint_r_index_proximal").range, [0.0, 1.47])


def test_base_is_welded_and_its_contacts_with_link1_are_excluded(robot_model):
    model, _ = robot_model
    base = model.body("robot/base").id
    link1 = model.body("robot/link1").id
    assert model.body_jntnum[base] == 0 and model.body_weldid[base] == 0
    assert model.nq == 7 + 12  # no free joint anywhere
    signatures = set(model.exclude_signature.tolist())
    assert (base << 16) + link1 in signatures or (link1 << 16) + base in signatures


def test_every_robot_body_is_gravity_compensated(robot):
    assert np.all(robot.model.body_gravcomp[robot.body_ids] == 1.0)


def test_home_pose_is_within_limits_and_collision_free(robot):
    q = robot.arm_qpos()
    np.testing.assert_allclose(q, HOME_QPOS_ARM)
    assert np.all(q >= robot.arm_limits[:, 0]) and np.all(q <= robot.arm_limits[:, 1])
    assert np.all(robot.hand_qpos() == robot.hand_limits[:, 0])  # open
    mujoco.mj_collision(robot.model, robot.data)
    assert robot.robot_contacts() == []
    # the closest pair of collision meshes are neighbouring open fingers, 4.7 mm apart
    clearance_m, geom1, geom2 = robot.self_clearance()
    assert clearance_m > 0.004, (geom1, geom2)


def test_self_clearance_sees_fingers_pressing_on_each_other(robot):
    robot.set_hand_command_normalized(np.ones(6))  # thumb opposed and closed onto the fingers
    for _ in range(600):
        mujoco.mj_step(robot.model, robot.data)
    clearance_m, geom1, geom2 = robot.self_clearance()
    assert clearance_m < 0.0 and "thumb" in geom1 + geom2
    assert robot.robot_contacts() != []


def test_home_pose_is_raised_in_front_of_the_base_with_the_hand_pointing_down(robot):
    T_base_flange = np.linalg.inv(robot.T_world_base()) @ robot.T_world_flange()
    assert 0.25 < T_base_flange[0, 3] < 0.5 and T_base_flange[2, 3] > 0.35
    assert T_base_flange[:3, 2] @ [0, 0, -1] > 0.999  # flange axis straight down
    tips_z = [p[2] for p in robot.fingertip_positions_world().values()]
    assert min(tips_z) > 0.2  # fingertips well above a table at base height


def test_hand_fingers_point_out_along_the_flange_axis(robot):
    T_flange = robot.T_world_flange()
    T_palm = robot.T_world_palm()
    z_flange = T_flange[:3, 2]
    assert T_palm[:3, 0] @ z_flange > 0.999  # palm x (to fingertips) along the flange axis
    middle = robot.fingertip_positions_world()["middle"] - T_flange[:3, 3]
    assert middle @ z_flange > 0.17  # the middle fingertip is ~18 cm out along the axis
    assert np.linalg.norm(middle - (middle @ z_flange) * z_flange) < 0.03
    # right hand: the thumb is on the index side (-y of the palm), in front of the palm (+z)
    thumb = robot.fingertip_positions_world()["thumb"] - T_palm[:3, 3]
    assert thumb @ T_palm[:3, 1] < -0.05 and thumb @ T_palm[:3, 2] > 0.0
    little = robot.fingertip_positions_world()["little"] - T_palm[:3, 3]
    assert little @ T_palm[:3, 1] > 0.02


def test_closing_fingers_moves_the_tips_towards_the_palm_normal(robot):
    before = robot.fingertip_positions_world()["index"]
    robot.set_hand_command_normalized(np.array([0, 0, 0, 1.0, 0, 0]))
    for _ in range(500):
        mujoco.mj_step(robot.model, robot.data)
    after = robot.fingertip_positions_world()["index"]
    T_palm = robot.T_world_palm()
    assert (after - before) @ T_palm[:3, 2] > 0.025  # curls to the palm side
    assert (after - before) @ T_palm[:3, 0] < -0.08  # and back towards the wrist


def test_base_pose_places_the_whole_robot(robot_model):
    model0, handle0 = robot_model
    r0 = handle0.bind(model0, mujoco.MjData(model0))
    r0.reset_home()
    T_world_base = T_from(0.7, [0.3, -0.2, 0.75])
    model, handle = build_robot_only_model(T_world_base, timestep_s=DT)
    r = handle.bind(model, mujoco.MjData(model))
    r.reset_home()
    np.testing.assert_allclose(r.T_world_base(), T_world_base, atol=1e-9)
    np.testing.assert_allclose(r.T_world_palm(), T_world_base @ r0.T_world_palm(), atol=1e-9)
    np.testing.assert_allclose(handle.T_world_base, T_world_base)


def test_robot_composes_into_a_world_spec_with_other_bodies_and_a_prefix():
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    box = spec.worldbody.add_body(name="box", pos=[0.6, 0, 0.05])
    box.add_freejoint()
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, 0.03])
    handle = add_robot(spec, np.eye(4), prefix="arm_a/")
    assert spec.option.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    model = spec.compile()
    data = mujoco.MjData(model)
    r = handle.bind(model, data)
    r.reset_home()
    assert r.arm_joint_names[0] == "arm_a/joint1"
    assert model.body("box").id not in r.body_ids
    assert len(r.geom_ids) == len(set(r.geom_ids)) and model.geom("arm_a/hand/r_palm_col").id in r.geom_ids
    for _ in range(250):
        mujoco.mj_step(model, data)
    assert r.robot_contacts(max_penetration_m=-0.001) == []


@pytest.mark.parametrize("feed_velocity", [True, False])
def test_arm_tracks_a_min_jerk_joint_trajectory(robot, feed_velocity):
    """Home to another pose in 2 s (up to 1 rad per joint, 0.94 rad/s peak).

    With the reference velocity fed forward the servo is a PD on position and velocity error and
    lags only by inertia and friction: under 0.01 rad. Without it, the kv term alone lags by
    kv/kp x velocity = 0.02 s x 0.94 rad/s = 0.019 rad, hence 0.03 there. After a 0.5 s hold the
    integrating-free servo sits within frictionloss/kp (1 N m / 500 N m/rad = 0.002 rad).
    """
    during, final = track(robot, OTHER_QPOS_ARM, duration_s=2.0, hold_s=0.5, feed_velocity=feed_velocity)
    assert during.max() < (0.01 if feed_velocity else 0.03)
    assert final.max() < 0.002
    assert robot.robot_contacts() == []


def test_arm_holds_home_against_gravity(robot):
    for _ in range(500):
        mujoco.mj_step(robot.model, robot.data)
    assert np.abs(robot.arm_qpos() - robot.home_qpos_arm).max() < 1e-3


def test_a_large_step_command_stays_stable(robot):
    target = robot.home_qpos_arm + 0.5
    robot.set_arm_targets(target)
    for _ in range(1000):
        mujoco.mj_step(robot.model, robot.data)
    assert np.all(np.isfinite(robot.data.qpos))
    assert np.abs(robot.arm_qpos() - target).max() < 0.005


@pytest.mark.parametrize(
    ("q", "match"),
    [
        (np.zeros(6), "7 finite"),
        (np.array([0, 3.0, 0, 0, 0, 0, 0]), "robot/joint2 = 3.0000 rad is outside"),
        (np.array([0, 0, 0, 0, 0, 0, np.inf]), "7 finite"),
    ],
)
def test_bad_arm_targets_raise_sim_error(robot, q, match):
    with pytest.raises(SimError, match=match):
        robot.set_arm_targets(q)


def test_velocity_feed_forward_shifts_the_servo_setpoint(robot):
    q = robot.home_qpos_arm
    robot.set_arm_targets(q, np.ones(7))
    kv_over_kp = np.array(robot_mod.ARM_KV) / np.array(robot_mod.ARM_KP)
    np.testing.assert_allclose(robot.data.ctrl[robot.arm_actuator_ids], q + kv_over_kp)


def test_binding_with_the_wrong_prefix_names_the_missing_element(robot_model):
    model, _ = robot_model
    with pytest.raises(SimError, match="no joint named 'other/joint1'"):
        Robot(model, mujoco.MjData(model), prefix="other/")


@pytest.mark.parametrize(
    ("T", "match"),
    [(np.eye(3), "4x4"), (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"), (np.diag([2.0, 1, 1, 1]), "orthonormal")],
)
def test_add_robot_rejects_bad_base_poses(T, match):
    with pytest.raises(SimError, match=match):
        add_robot(mujoco.MjSpec(), T)


def test_add_robot_rejects_an_empty_prefix():
    with pytest.raises(SimError, match="prefix"):
        add_robot(mujoco.MjSpec(), np.eye(4), prefix="")
