import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import CollisionMode
from zerodex.motion.transit import JointPath, TransitSettings, check_path_densely, plan_transit
from tests.motion.helpers import box_object, planning_model, table


@pytest.fixture(scope="module")
def ends():
    free = planning_model()
    q0 = free.home_q_arm_rad
    qa, qb = q0.copy(), q0.copy()
    qa[0], qb[0] = 0.8, -0.8  # swing the arm from one side to the other through home
    return free, qa, qb


def test_free_straight_line_is_taken_as_is(ends):
    free, qa, qb = ends
    path = plan_transit(free, qa, qb)
    assert isinstance(path, JointPath) and path.planner == "straight"
    assert np.allclose(path.q_rad, [qa, qb])


@pytest.mark.parametrize("planner", ["ompl", "batch"])
def test_blocked_line_is_planned_around_and_the_path_passes_a_finer_check(ends, planner):
    free, qa, qb = ends
    palm = free.T_world_palm(free.home_q_arm_rad)[:3, 3]
    post = box_object("post", (palm[0], palm[1], palm[2] - 0.05), (0.06, 0.06, 0.30), fixed=True)
    pm = planning_model([table(), post])
    assert pm.first_collision(free.home_q_arm_rad) is not None  # the straight line is blocked
    path = plan_transit(pm, qa, qb, seed=3, settings=TransitSettings(planner=planner, partial_extend=True))
    assert isinstance(path, JointPath) and path.planner == "rrtconnect", path
    assert np.allclose(path.q_rad[0], qa) and np.allclose(path.q_rad[-1], qb)
    # Independent re-check at twice the dense resolution of the planner's own re-check.
    assert check_path_densely(pm, path.q_rad, step_rad=0.0025) is None
    assert path.length_rad >= np.linalg.norm(qb - qa) - 1e-9


def test_goal_in_collision_is_rejected_with_the_pair(ends):
    free, qa, _ = ends
    q_low = free.home_q_arm_rad.copy()
    q_low[1] = 1.2
    result = plan_transit(free, qa, q_low)
    assert isinstance(result, Infeasible) and result.waypoint == 1 and result.reason.endswith("/table")


def test_goal_past_a_joint_limit_is_rejected(ends):
    free, qa, _ = ends
    q_bad = free.home_q_arm_rad.copy()
    q_bad[3] = 4.5
    result = plan_transit(free, qa, q_bad)
    assert isinstance(result, Infeasible) and result.reason == "joint_limit" and result.waypoint == 1


def test_dense_check_finds_a_collision_between_free_ends(ends):
    free, qa, qb = ends
    palm = free.T_world_palm(free.home_q_arm_rad)[:3, 3]
    post = box_object("post", (palm[0], palm[1], palm[2] - 0.05), (0.06, 0.06, 0.30), fixed=True)
    pm = planning_model([table(), post])
    result = check_path_densely(pm, np.stack([qa, qb]))
    assert isinstance(result, Infeasible) and "post" in result.reason and result.waypoint == 0


def test_settings_and_inputs_are_validated(ends):
    free, qa, _ = ends
    with pytest.raises(MotionError):
        TransitSettings(time_limit_s=0.0)
    with pytest.raises(MotionError, match="7 finite"):
        plan_transit(free, qa, np.zeros(3))


def test_no_time_left_for_the_planner_is_no_path(ends):
    free, qa, qb = ends
    palm = free.T_world_palm(free.home_q_arm_rad)[:3, 3]
    post = box_object("post", (palm[0], palm[1], palm[2] - 0.05), (0.06, 0.06, 0.30), fixed=True)
    pm = planning_model([table(), post])
    result = plan_transit(pm, qa, qb, settings=TransitSettings(time_limit_s=1e-6))
    assert isinstance(result, Infeasible) and result.reason == "no_path" and result.waypoint is None


def test_batched_planner_plans_under_the_transits_mode_and_repeats_itself_for_a_seed(ends):
    """The xArm7 model has no batched query of its own: the batched planner asks it row by row
    under the transit's mode. A block held below the palm is what the post blocks here (the open
    hand alone would pass over it), and the same seed gives the same path."""
    free, qa, qb = ends
    palm = free.T_world_palm(free.home_q_arm_rad)[:3, 3]
    post = box_object("post", (palm[0], palm[1], palm[2] - 0.30), (0.06, 0.06, 0.30), fixed=True)
    block = box_object("block", (1.0, 1.0, 0.80), (0.04, 0.04, 0.12))
    pm = planning_model([table(), post, block])
    T_world_held = np.eye(4)  # upright, 12 cm below the palm: its lower 3 cm inside the post
    T_world_held[:3, 3] = palm + (0.0, 0.0, -0.12)
    T_palm_block = np.linalg.inv(free.T_world_palm(free.home_q_arm_rad)) @ T_world_held
    holding = CollisionMode(pm.open_hand_rad, attached="block", T_palm_obj=T_palm_block)
    assert pm.first_collision(free.home_q_arm_rad) is None  # the open hand clears the post
    assert pm.first_collision(free.home_q_arm_rad, holding) is not None  # the held block does not
    settings = TransitSettings(planner="batch", partial_extend=True, shortcut_tries=10)
    first = plan_transit(pm, qa, qb, holding, settings, seed=5)
    assert isinstance(first, JointPath) and first.planner == "rrtconnect", first
    assert check_path_densely(pm, first.q_rad, holding, step_rad=0.0025) is None
    again = plan_transit(pm, qa, qb, holding, settings, seed=5)
    assert isinstance(again, JointPath) and np.array_equal(again.q_rad, first.q_rad)
