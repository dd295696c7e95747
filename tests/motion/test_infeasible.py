import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible


@pytest.mark.parametrize("reason", ["unreachable", "joint_limit", "singular", "too_fast", "no_path", "collision:r_palm/table"])
def test_known_reasons_are_accepted(reason):
    why = Infeasible(reason, 3)
    assert why.in_segment("carry").segment == "carry" and why.to_json()["waypoint"] == 3


@pytest.mark.parametrize("reason", ["", "blocked", "collision:", "collision:table"])
def test_unknown_reasons_raise(reason):
    with pytest.raises(MotionError, match="unknown reason"):
        Infeasible(reason)


def test_kind_merges_collision_pairs():
    assert Infeasible("collision:a/b").kind == "collision" and Infeasible("too_fast").kind == "too_fast"
