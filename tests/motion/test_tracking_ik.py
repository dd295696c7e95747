import math

import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import ArmLimits
from zerodex.motion.tracking_ik import (
    JointTrajectory,
    TrackingTolerances,
    pose_errors,
    solve_palm_pose,
    track_palm_poses,
)
from tests.motion.helpers import line_of_poses, planning_model


@pytest.fixture(scope="module")
def pm():
    return planning_model()


def test_reachable_line_is_tracked_within_tolerances(pm):
    q0 = pm.home_q_arm_rad
    targets = line_of_poses(pm.T_world_palm(q0), (0.12, 0.05, -0.15), 30)
    result = track_palm_poses(pm, targets, 0.05, q0)
    assert isinstance(result, JointTrajectory), result
    tol = TrackingTolerances()
    assert result.position_error_m.max() <= tol.position_m
    assert result.orientation_error_rad.max() <= tol.orientation_rad
    for q, T in zip(result.q_rad, targets):  # independent check by forward kinematics
        dp, dr = pose_errors(pm.T_world_palm(q), T)
        assert dp <= tol.position_m and dr <= tol.orientation_rad
        assert pm.limits.first_violation(q) is None and pm.first_collision(q) is None
    assert np.allclose(np.diff(result.t_s), 0.05)


def test_pose_a_metre_beyond_reach_is_unreachable_at_its_waypoint(pm):
    q0 = pm.home_q_arm_rad
    targets = line_of_poses(pm.T_world_palm(q0), (1.2, 0.0, 0.0), 10)
    result = track_palm_poses(pm, targets, 0.05, q0)
    assert isinstance(result, Infeasible) and result.reason == "unreachable"
    assert result.waypoint in (5, 9)  # found by early rejection: the middle or the last waypoint


def test_pose_inside_the_table_is_rejected_as_a_collision(pm):
    q0 = pm.home_q_arm_rad
    T = pm.T_world_palm(q0)
    T[2, 3] = 0.74
    result = solve_palm_pose(pm, T, q0)
    assert isinstance(result, Infeasible) and result.reason.startswith("collision:") and result.reason.endswith("/table")


def test_pose_past_a_joint_limit_is_rejected_as_joint_limit():
    wide = planning_model()
    q_goal = wide.home_q_arm_rad.copy()
    q_goal[3] = 1.6
    T_goal = wide.T_world_palm(q_goal)
    lim = wide.limits
    upper = lim.upper_rad.copy()
    upper[3] = 1.2  # the elbow may not bend as far as the goal needs
    narrow = planning_model(limits=ArmLimits(lim.lower_rad, upper, lim.velocity_rad_s, lim.acceleration_rad_s2))
    result = solve_palm_pose(narrow, T_goal, narrow.home_q_arm_rad)
    assert isinstance(result, Infeasible) and result.reason == "joint_limit", result


def test_binding_segment_faster_than_the_joints_is_too_fast(pm):
    q0 = pm.home_q_arm_rad
    targets = line_of_poses(pm.T_world_palm(q0), (0.0, 0.15, 0.0), 5)
    assert isinstance(track_palm_poses(pm, targets, 0.002, q0), JointTrajectory)  # free: timing is not ours
    result = track_palm_poses(pm, targets, 0.002, q0, binding=True)
    assert isinstance(result, Infeasible) and result.reason == "too_fast" and result.waypoint == 1


def test_bad_inputs_raise(pm):
    with pytest.raises(MotionError, match=r"\(T, 4, 4\)"):
        track_palm_poses(pm, np.eye(4), 0.1, pm.home_q_arm_rad)
    with pytest.raises(MotionError, match="dt_s"):
        track_palm_poses(pm, np.eye(4)[None], 0.0, pm.home_q_arm_rad)
    with pytest.raises(MotionError, match="7 finite"):
        track_palm_poses(pm, np.eye(4)[None], 0.1, np.zeros(6))


def test_pose_errors_measure_translation_and_angle():
    T = np.eye(4)
    U = np.eye(4)
    U[:3, 3] = (0.003, 0.004, 0.0)
    c, s = math.cos(0.1), math.sin(0.1)
    U[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    dp, dr = pose_errors(T, U)
    assert dp == pytest.approx(0.005) and dr == pytest.approx(0.1)


def test_a_cold_solve_reaches_every_pose_the_arm_can_take():
    # palm poses of random collision-free configurations are reachable by construction; from the
    # home pose alone the damped steps miss some (38 of these 40 when measured), the restarts none
    from tests.motion.helpers import table
    from zerodex.motion.tracking_ik import TrackingTolerances, _solver_for

    pm = planning_model([table()])
    solver, tol = _solver_for(pm), TrackingTolerances()
    rng = np.random.default_rng(5)
    lo, hi = pm.limits.lower_rad, pm.limits.upper_rad
    targets = []
    while len(targets) < 40:
        q = rng.uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
        if pm.is_free(q):
            targets.append(pm.T_world_palm(q).copy())
    missed_once = reached = 0
    for T in targets:
        _, p1, r1 = solver._cold_once(T, pm.home_q_arm_rad, tol)
        missed_once += not (p1 <= tol.position_m and r1 <= tol.orientation_rad)
        _, p, r = solver.cold_solve(T, pm.home_q_arm_rad, tol)
        reached += p <= tol.position_m and r <= tol.orientation_rad
    assert missed_once >= 1 and reached == len(targets)


def test_a_pose_whose_first_solution_collides_is_reached_with_another_elbow():
    import mujoco

    from tests.motion.helpers import box_object, table

    free = planning_model()
    q0 = free.home_q_arm_rad
    T = free.T_world_palm(q0)
    elbow = free.data.xpos[mujoco.mj_name2id(free.model, mujoco.mjtObj.mjOBJ_BODY, "robot/link4")].copy()
    # a lamp just above the elbow the IK lands on from the home configuration
    lamp = box_object("lamp", tuple(elbow + [0.0, 0.0, 0.08]), (0.06, 0.06, 0.06), fixed=True)
    pm = planning_model([table(), lamp])
    assert pm.first_collision(q0) is not None and pm.first_collision(q0).reason.startswith("collision:lamp/link4")
    q = solve_palm_pose(pm, T, q0)
    assert not isinstance(q, Infeasible)
    assert pm.first_collision(q) is None
    pos_err, rot_err = pose_errors(pm.T_world_palm(q), T)
    assert pos_err <= 0.005 and rot_err <= math.radians(3.0)
    # a tracked segment starting there too, rather than being refused at its first waypoint
    result = track_palm_poses(pm, line_of_poses(T, (0.0, 0.0, -0.05), 12), 0.05, q0)
    assert not isinstance(result, Infeasible)


def test_a_segment_that_must_start_at_its_seed_starts_there_or_fails_there():
    import mujoco

    from tests.motion.helpers import box_object, table

    free = planning_model()
    q0 = free.home_q_arm_rad
    T = free.T_world_palm(q0)
    line = line_of_poses(T, (0.0, 0.0, -0.05), 12)
    clear = track_palm_poses(free, line, 0.05, q0, start_at_seed=True)
    assert not isinstance(clear, Infeasible) and np.array_equal(clear.q_rad[0], q0)
    # with the seed's elbow in a lamp, the free start takes another elbow; a fixed start may not
    elbow = free.data.xpos[mujoco.mj_name2id(free.model, mujoco.mjtObj.mjOBJ_BODY, "robot/link4")].copy()
    lamp = box_object("lamp", tuple(elbow + [0.0, 0.0, 0.08]), (0.06, 0.06, 0.06), fixed=True)
    pm = planning_model([table(), lamp])
    moved = track_palm_poses(pm, line, 0.05, q0)
    assert not isinstance(moved, Infeasible) and np.max(np.abs(moved.q_rad[0] - q0)) > 0.1
    fixed = track_palm_poses(pm, line, 0.05, q0, start_at_seed=True)
    assert isinstance(fixed, Infeasible) and fixed.waypoint == 0 and fixed.reason.startswith("collision:lamp/")
