"""Backing out of an interrupted execution: release, straight lift, transit home; typed refusals."""

import numpy as np
import pytest

from zerodex.motion import Infeasible, ManipulationSettings, build_planning_model, plan_manipulation
from zerodex.motion.errors import MotionError
from zerodex.motion.recovery import RECOVERY_LIFT_M, plan_recovery
from zerodex.motion.robot_model import CollisionMode


@pytest.fixture(scope="module")
def pressing():
    """(planning model, the arm pressing the wrapper as a drag begins, the press's hand command)."""
    from zerodex.execution.support import settle_on_supports
    from zerodex.grasp.hand_model import HandModel
    from zerodex.motion.press_slide import SLIDE_DT_S, press_candidate, slide_trajectory
    from zerodex.sim.env import SimEnv

    with SimEnv("throw_away_trash", 1, views=1) as env:
        known, _ = settle_on_supports(env.known_objects())
        q0, T_base = env.robot_state().q_arm_rad, env.T_world_base()
    wrapper = next(k for k in known if k.name == "trash")
    candidate = press_candidate(HandModel.load(), wrapper, (1, 0))
    model = build_planning_model(list(known), T_base, supports=("table",))
    plan = plan_manipulation(model, "trash", candidate, slide_trajectory(wrapper.T_world_obj, (0, -1), 0.06),
                             SLIDE_DT_S, q0, ManipulationSettings(tips_at_release=True))
    assert not isinstance(plan, Infeasible), plan
    return model, plan.segment("carry").q_rad[0], candidate.hand_closed_rad, (list(known), T_base)


def test_from_a_press_the_hand_opens_lifts_straight_up_and_goes_home(pressing):
    model, q_press, hand, _ = pressing
    plan = plan_recovery(model, q_press, hand, near="trash")
    assert not isinstance(plan, Infeasible), plan
    assert [s.kind for s in plan.segments] == ["release", "retreat", "return"]
    release, retreat, back = plan.segments
    assert np.allclose(release.q_rad, q_press) and np.allclose(release.hand_start_rad, hand)
    assert np.allclose(release.hand_end_rad, model.open_hand_rad)
    T0, T1 = model.T_world_palm(q_press), model.T_world_palm(retreat.q_rad[-1])
    assert T1[2, 3] - T0[2, 3] == pytest.approx(RECOVERY_LIFT_M, abs=0.002)
    assert np.linalg.norm(T1[:2, 3] - T0[:2, 3]) < 0.002  # straight up
    assert np.allclose(back.q_rad[-1], model.home_q_arm_rad, atol=1e-6)
    strict = CollisionMode(model.open_hand_rad)
    assert all(model.first_collision(q, strict) is None for q in back.q_rad[::5])
    t, q, _, _ = plan.sampled()
    assert np.all(np.diff(t) > 0) and q.shape[1] == 7
    assert plan.robot_trajectory().spans[0].holding is None  # nothing is carried


def test_something_over_the_hand_refuses_the_lift(pressing):
    from tests.motion.helpers import box_object

    model, q_press, hand, (known, T_base) = pressing
    above = model.T_world_palm(q_press)[:3, 3] + (0.0, 0.0, 0.06)
    shelf = box_object("shelf", tuple(above), (0.3, 0.3, 0.02), fixed=True)
    blocked = build_planning_model(known + [shelf], T_base, supports=("table",))
    refused = plan_recovery(blocked, q_press, hand, near="trash")
    assert isinstance(refused, Infeasible) and refused.segment == "retreat" and "shelf" in refused.reason


def test_bad_inputs_are_motion_errors(pressing):
    model, q_press, hand, _ = pressing
    with pytest.raises(MotionError, match=r"q_arm_rad \(7,\)"):
        plan_recovery(model, q_press[:6], hand)
    with pytest.raises(MotionError, match="lift_m"):
        plan_recovery(model, q_press, hand, lift_m=0.0)
    with pytest.raises(MotionError, match="not a movable known object"):
        plan_recovery(model, q_press, hand, near="table")
