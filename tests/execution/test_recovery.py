"""Backing the robot out after an execution that stopped part-way, in physics."""

import numpy as np

from zerodex.env import RobotTrajectory
from zerodex.execution.recovery import recover
from zerodex.execution.support import settle_on_supports
from zerodex.grasp.hand_model import HandModel
from zerodex.motion import Infeasible, ManipulationSettings, build_planning_model, plan_manipulation
from zerodex.motion.press_slide import SLIDE_DT_S, press_candidate, slide_trajectory
from zerodex.robot import HOME_QPOS_ARM
from zerodex.sim.env import SimEnv


def _until(traj: RobotTrajectory, kind: str) -> RobotTrajectory:
    """The trajectory up to the end of its span `kind`: where an execution stopped there leaves the robot."""
    spans = traj.spans[:[s.kind for s in traj.spans].index(kind) + 1]
    n = spans[-1].stop
    return RobotTrajectory(traj.t_s[:n], traj.q_arm_rad[:n], traj.qd_arm_rad_s[:n], traj.hand_rad[:n], spans, traj.rate_hz)


def test_a_hand_left_pressing_on_the_table_is_taken_home_without_dragging_the_object():
    with SimEnv("throw_away_trash", 1, views=1) as env:
        known, _ = settle_on_supports(env.known_objects())
        wrapper = next(k for k in known if k.name == "trash")
        model = build_planning_model(list(known), env.T_world_base(), supports=("table",))
        plan = plan_manipulation(model, "trash", press_candidate(HandModel.load(), wrapper, (1, 0)),
                                 slide_trajectory(wrapper.T_world_obj, (0, -1), 0.06), SLIDE_DT_S,
                                 env.robot_state().q_arm_rad, ManipulationSettings(tips_at_release=True))
        assert not isinstance(plan, Infeasible), plan
        pressed = env.execute(_until(plan.robot_trajectory(), "close"))  # stops with the fingertips pressing
        assert pressed.completed
        before = env.scene.world.T_world_obj("trash").copy()
        stuck = env.robot_state().q_arm_rad
        back = recover(env, "trash")
        after = env.scene.world.T_world_obj("trash")
        q_home = env.robot_state().q_arm_rad
    assert np.max(np.abs(stuck - np.asarray(HOME_QPOS_ARM))) > 0.3  # it was far from home
    assert back.done and back.detail == "home" and back.to_json()["done"]
    assert np.max(np.abs(q_home - np.asarray(HOME_QPOS_ARM))) < 0.05
    assert np.linalg.norm(after[:3, 3] - before[:3, 3]) < 0.01  # let go of, not dragged along


def test_an_unknown_object_is_no_reason_not_to_back_out():
    with SimEnv("throw_away_trash", 1, views=1) as env:
        back = recover(env, "no such object")
        q = env.robot_state().q_arm_rad
    assert back.done  # from home to home
    assert np.max(np.abs(q - np.asarray(HOME_QPOS_ARM))) < 0.05
