from types import SimpleNamespace

import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.plan import GraspCandidate, MotionPlan, Segment, candidate_from_grasp


def test_candidate_from_a_grasp_takes_its_pose_score_and_commands():
    g = SimpleNamespace(object_name="mug", method="template", T_obj_palm=np.eye(4), score=0.7,
                        q_pregrasp_rad=np.zeros(6), q_grasp_rad=np.full(6, 0.2), q_squeeze_rad=np.full(6, 0.3))
    c = candidate_from_grasp(g)
    assert c.score == 0.7 and np.allclose(c.hand_closed_rad, 0.3) and np.allclose(c.hand_open_rad, 0.0)
    assert c.label == "mug/template"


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
