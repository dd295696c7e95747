import pytest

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
