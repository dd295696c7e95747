"""SimEnv: the Env protocol, seeded pose errors, and trajectories executed in physics with the monitors."""

import numpy as np
import pytest

from zerodex.env import Env, EnvError, RobotTrajectory, TrajectorySpan
from zerodex.robot import normalized_to_rad
from zerodex.sim.env import SimEnv, _draw_pose_errors

SCENARIO, SEED = "throw_away_trash", 0


@pytest.fixture(scope="module")
def env():
    e = SimEnv(SCENARIO, SEED, views=1)
    yield e
    e.close()


@pytest.fixture
def fresh(env):
    env.scene.reset()
    return env


def _side_wrap(known, name, height_m=0.085, closure=0.7):
    """A side wrap of the upright can: palm facing +x (away from the robot) at `height_m` above the
    table, fingers along -y, 3 cm back so they curl round the far side, the thumb turning in while
    the hand closes. (The stand-in top-down candidates of bench.motion_problems keep the fingertips
    2 cm above the table and close above a 12 cm can: they never touch it.)"""
    from zerodex.motion import GraspCandidate

    obj = {o.name: o for o in known}[name]
    v = obj.mesh_world().vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    z, x = np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    pos = (lo + hi) / 2
    pos[2] = lo[2] + height_m
    T[:3, 3] = pos - z * ((hi[0] - lo[0]) / 2 + 0.005) - 0.03 * x
    closed = normalized_to_rad(np.array([closure] * 4 + [0.6, 1.0]))
    return GraspCandidate(np.linalg.inv(obj.T_world_obj) @ T, 1.0, closed, np.zeros(6), label="side_wrap")


def _plan(env, grasp):
    from zerodex.bench.motion_problems import scenario_problem
    from zerodex.motion import MotionPlan, build_planning_model, plan_manipulation

    problem = scenario_problem(SCENARIO, SEED, scene=env.scene)
    model = build_planning_model(problem.known, problem.T_world_base)
    plan = plan_manipulation(model, problem.object_name, grasp(problem.known, problem.object_name),
                             problem.T_world_obj_traj, problem.dt_s)
    assert isinstance(plan, MotionPlan), plan
    return plan


def _hold_at(q, n=100, rate=100.0):
    t = np.arange(n) / rate
    return RobotTrajectory(t, np.repeat(q[None], n, axis=0), np.zeros((n, 7)), np.zeros((n, 6)),
                           (TrajectorySpan("transit", 0, n),), rate)


def test_sim_env_is_an_env(env):
    assert isinstance(env, Env)
    state = env.robot_state()
    assert state.q_arm_rad.shape == (7,) and state.hand_rad.shape == (6,) and state.hand_force.shape == (6,)
    assert env.T_world_base().shape == (4, 4)


def test_known_object_poses_are_off_by_the_stated_error(fresh):
    for obj in fresh.known_objects():
        if obj.name == "table":
            continue
        dist_m, angle_deg = fresh.pose_error(obj.name)
        assert dist_m == pytest.approx(0.003, abs=1e-9)
        assert angle_deg == pytest.approx(2.0, abs=1e-6)


def test_pose_errors_are_seeded():
    names = ["trash", "bin", "distractor_0"]
    a, b, c = _draw_pose_errors(names, 0, 0.003, 2.0), _draw_pose_errors(names, 0, 0.003, 2.0), _draw_pose_errors(names, 1, 0.003, 2.0)
    assert all(np.array_equal(a[n], b[n]) for n in names)
    assert not np.allclose(a["trash"], c["trash"])


def test_a_joint_target_jump_is_a_tracking_error(fresh):
    q0 = fresh.robot_state().q_arm_rad
    traj = _hold_at(q0)
    q = traj.q_arm_rad.copy()
    q[50:, 1] += 0.3  # joint 2 target jumps by 0.3 rad at t = 0.5 s
    report = fresh.execute(RobotTrajectory(traj.t_s, q, traj.qd_arm_rad_s, traj.hand_rad, traj.spans, 100.0))
    assert not report.completed and report.reason == "tracking_error"
    assert 0.5 <= report.failed_at_s <= 0.6
    assert report.max_tracking_error_rad > fresh.limits.tracking_limit_rad
    assert "joint2" in report.detail


def test_holding_still_completes_without_failure(fresh):
    report = fresh.execute(_hold_at(fresh.robot_state().q_arm_rad, n=30))
    assert report.completed and report.reason is None
    assert report.max_tracking_error_rad < 0.01
    assert "pose_history" in report.sim_only
    history = report.sim_only["pose_history"]
    assert history["objects"]["trash"].shape[1:] == (4, 4) and len(history["t_s"]) == len(history["objects"]["trash"])


def test_a_trajectory_away_from_the_robot_is_refused(fresh):
    q = fresh.robot_state().q_arm_rad + 0.2
    with pytest.raises(EnvError, match="starts"):
        fresh.execute(_hold_at(q, n=5))


@pytest.mark.slow
def test_fingers_closing_beside_the_object_report_grasp_lost(fresh):
    plan = _plan(fresh, lambda known, name: _side_wrap(known, name, height_m=0.235))  # palm 15 cm too high
    report = fresh.execute(plan.robot_trajectory())
    assert not report.completed and report.reason == "grasp_lost"  # the issue's `dropped`
    assert report.failed_span == "carry"
    assert not report.hand_stalled
    assert fresh.evaluate()["success"] is False


@pytest.mark.slow
def test_a_side_wrap_lifts_the_can_in_physics(fresh):
    plan = _plan(fresh, _side_wrap)
    z0 = fresh.scene.world.T_world_obj("trash")[2, 3]
    report = fresh.execute(plan.robot_trajectory())
    assert report.sim_only["held_rise_m"] > 0.05
    history = report.sim_only["pose_history"]
    assert history["objects"]["trash"][:, 2, 3].max() - z0 > 0.05
