from types import SimpleNamespace

import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.plan import (LIMIT_TOLERANCE_RAD, GraspCandidate, MotionPlan, Segment, candidate_from_grasp,
                                 hold_command, hold_within_tolerance)
from zerodex.robot import ARM_JOINT_LIMITS_RAD, driver_ranges_rad


def test_candidate_from_a_grasp_takes_its_pose_score_and_commands():
    g = SimpleNamespace(object_name="mug", method="template", T_obj_palm=np.eye(4), score=0.7,
                        q_pregrasp_rad=np.zeros(6), q_grasp_rad=np.full(6, 0.2), q_squeeze_rad=np.full(6, 0.3))
    c = candidate_from_grasp(g)
    assert c.score == 0.7 and np.allclose(c.hand_closed_rad, 0.3) and np.allclose(c.hand_open_rad, 0.0)
    assert c.label == "mug/template"


def test_a_firmer_hold_scales_the_squeeze_margin_within_the_driver_ranges():
    lim = driver_ranges_rad()
    q_grasp = np.array([0.5, 0.5, 0.5, 0.5, 0.55, 0.3])
    q_squeeze = np.array([0.65, 0.65, 0.5, 0.65, 0.6, 0.3])  # the middle touched nothing: no margin
    assert np.array_equal(hold_command(q_grasp, q_squeeze), q_squeeze)
    held = hold_command(q_grasp, q_squeeze, 4.0 / 3.0)
    assert np.allclose(held[[0, 1, 3]], 0.7)  # 0.15 rad of margin becomes 0.2 rad: kp 5 x 0.2 = the 1 N m limit
    assert held[2] == 0.5 and held[5] == 0.3  # no margin, no change
    assert held[4] == pytest.approx(min(0.55 + 0.05 * 4.0 / 3.0, lim[4, 1]))
    near_limit = hold_command(lim[:, 1] - 0.01, lim[:, 1], 2.0)
    assert np.all(near_limit <= lim[:, 1]) and np.allclose(near_limit, lim[:, 1])
    g = SimpleNamespace(object_name="mug", method="template", T_obj_palm=np.eye(4), score=0.7,
                        q_pregrasp_rad=np.zeros(6), q_grasp_rad=q_grasp, q_squeeze_rad=q_squeeze)
    assert np.allclose(candidate_from_grasp(g, hold_scale=4.0 / 3.0).hand_closed_rad, held)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(MotionError, match="scale must be positive"):
            hold_command(q_grasp, q_squeeze, bad)
    with pytest.raises(MotionError, match="6 finite angles"):
        hold_command(q_grasp[:5], q_squeeze[:5], 1.2)


def test_plan_samples_join_segments_and_interpolate_the_hand():
    t = np.array([0.0, 0.5, 1.0])
    a = Segment("close", t, np.zeros((3, 7)), np.zeros((3, 7)), np.zeros(6), np.ones(6))
    b = Segment("carry", t + 1.0, np.zeros((3, 7)), np.zeros((3, 7)), np.ones(6), np.ones(6))
    plan = MotionPlan((a, b), GraspCandidate(np.eye(4), 1.0, np.ones(6)), "mug")
    ts, q, qd, hand = plan.sampled()
    assert np.allclose(ts, [0.0, 0.5, 1.0, 1.5, 2.0]) and np.allclose(hand[1], 0.5)
    assert plan.duration_s == 2.0 and plan.segment("carry") is b
    with pytest.raises(MotionError, match="no segment"):
        plan.segment("retreat")


def test_robot_trajectory_has_a_span_per_segment_and_the_carry_holds_the_object():
    t = np.array([0.0, 0.5, 1.0])
    a = Segment("close", t, np.zeros((3, 7)), np.zeros((3, 7)), np.zeros(6), np.ones(6))
    b = Segment("carry", t + 1.0, np.ones((3, 7)), np.zeros((3, 7)), np.ones(6), np.ones(6), binding=True)
    traj = MotionPlan((a, b), GraspCandidate(np.eye(4), 1.0, np.ones(6)), "mug").robot_trajectory()
    assert [(s.kind, s.start, s.stop, s.holding, s.binding) for s in traj.spans] == [
        ("close", 0, 3, None, False), ("carry", 3, 5, "mug", True)]
    assert traj.rate_hz == pytest.approx(2.0) and traj.q_arm_rad.shape == (5, 7)
    assert np.allclose(traj.hand_rad[1], 0.5) and traj.span_at(4).kind == "carry"


def test_a_joint_the_planner_let_past_its_limit_within_tolerance_reaches_the_env_on_the_limit():
    # throw_away_trash seed 16: the slide's plan had joint2 1e-7 rad past 2.0944, inside the
    # planner's tolerance, and the environment (which allows 1e-9) refused the whole slide
    lim = np.asarray(ARM_JOINT_LIMITS_RAD)
    q = np.tile(0.5 * (lim[:, 0] + lim[:, 1]), (3, 1))
    q[0, 1] = lim[1, 1] + 0.5 * LIMIT_TOLERANCE_RAD
    q[1, 3] = lim[3, 0] - 0.5 * LIMIT_TOLERANCE_RAD
    q[2, 5] = lim[5, 1] + 5e-3  # an overshoot beyond the tolerance stays, for the env to refuse
    held = hold_within_tolerance(q, lim)
    assert held[0, 1] == lim[1, 1] and held[1, 3] == lim[3, 0] and held[2, 5] == q[2, 5]
    assert np.array_equal(np.delete(held.ravel(), [1, 10, 19]), np.delete(q.ravel(), [1, 10, 19]))
    t = np.array([0.0, 0.5, 1.0])
    seg = Segment("carry", t, q, np.zeros((3, 7)), np.ones(6), np.ones(6))
    traj = MotionPlan((seg,), GraspCandidate(np.eye(4), 1.0, np.ones(6)), "mug").robot_trajectory()
    assert traj.q_arm_rad[0, 1] == lim[1, 1] and traj.q_arm_rad[2, 5] == q[2, 5]


def test_bad_values_raise():
    with pytest.raises(MotionError, match="kind"):
        Segment("dance", np.zeros(1), np.zeros((1, 7)), np.zeros((1, 7)), np.zeros(6), np.zeros(6))
    with pytest.raises(MotionError, match="orthonormal"):
        GraspCandidate(np.diag([2.0, 1.0, 1.0, 1.0]), 1.0, np.zeros(6))


def test_a_candidate_pickled_before_the_approach_direction_existed_unpickles_with_none():
    import pickle

    from zerodex.motion.plan import GraspCandidate

    c = GraspCandidate(np.eye(4), 1.0, np.zeros(6), label="old")
    state = dict(c.__dict__)
    del state["approach_palm"]
    old = GraspCandidate.__new__(GraspCandidate)
    old.__setstate__(state)
    assert old.approach_palm is None and old.label == "old"
    tilted = GraspCandidate(np.eye(4), 1.0, np.zeros(6), approach_palm=np.array([0.0, 0.5, 0.866]))
    assert np.allclose(pickle.loads(pickle.dumps(tilted)).approach_palm, tilted.approach_palm)
