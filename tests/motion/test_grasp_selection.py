import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.grasp_selection import select_grasp
from tests.motion.helpers import planning_model, table
from tests.motion.test_manipulation import CUP, top_grasp, transfer


@pytest.fixture(scope="module")
def pm():
    return planning_model([table(), CUP])


def test_best_scored_infeasible_grasp_is_rejected_and_the_next_one_chosen(pm):
    bad = top_grasp("in_table", score=0.9, height_m=-0.08)
    good = top_grasp("top", score=0.5)
    worse = top_grasp("unused", score=0.1)
    pick = select_grasp([worse, good, bad], pm, "cup", transfer(), 0.05)
    assert pick.feasible and pick.grasp is good
    assert [g.label for g, _ in pick.rejected] == ["in_table"]
    assert pick.rejected[0][1].segment == "carry" and pick.reason_counts() == {"collision": 1}


def test_no_feasible_grasp_returns_every_reason(pm):
    pick = select_grasp([top_grasp("a", 1.0, -0.08), top_grasp("b", 0.5, -0.09)], pm, "cup", transfer(), 0.05)
    assert not pick.feasible and pick.plan is None and len(pick.rejected) == 2
    assert [g.label for g, _ in pick.rejected] == ["a", "b"]


def test_a_spent_time_budget_stops_before_the_next_candidate(pm):
    # The first candidate is always tried; with a budget far below one plan's cost the rest are not.
    grasps = [top_grasp("a", 1.0, -0.08), top_grasp("b", 0.5, -0.09), top_grasp("top", 0.1)]
    pick = select_grasp(grasps, pm, "cup", transfer(), 0.05, time_budget_s=1e-6)
    assert pick.out_of_time and not pick.feasible and [g.label for g, _ in pick.rejected] == ["a"]
    full = select_grasp(grasps, pm, "cup", transfer(), 0.05, time_budget_s=60.0)
    assert not full.out_of_time and full.feasible and full.grasp.label == "top"
    with pytest.raises(MotionError):
        select_grasp(grasps, pm, "cup", transfer(), 0.05, time_budget_s=0.0)
