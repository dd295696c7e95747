"""Dragging a wrapper to the table's edge in physics, closed loop on the estimates; typed refusals."""

import numpy as np
import pytest

from zerodex.execution.errors import ExecutionError
from zerodex.execution.slide import EDGE_TOLERANCE_M, slide_object, slide_to_edge
from zerodex.motion.press_slide import EDGE_OVERHANG_M
from zerodex.sim.env import SimEnv


def test_a_wrapper_is_dragged_until_it_overhangs_the_edge():
    with SimEnv("throw_away_trash", 1, views=1) as env:
        before = env.scene.world.T_world_obj("trash").copy()
        result = slide_to_edge(env, "trash")
        after = env.scene.world.T_world_obj("trash")
    assert result.done and result.edge_y_m == pytest.approx(-0.45, abs=0.01)
    assert result.past_edge_m >= EDGE_OVERHANG_M - EDGE_TOLERANCE_M
    assert 1 <= len(result.executed) <= 3 and all(a.refused is None for a in result.executed)
    assert result.executed[0].past_edge_before_m < 0  # it started on the table, short of the edge
    # the simulator agrees: it moved towards the edge, over it by about the estimate, still on the table
    assert after[1, 3] < before[1, 3] - 0.15 and abs(after[2, 3] - before[2, 3]) < 0.005
    doc = result.to_json()
    assert doc["done"] and doc["attempts"][0]["execution"]["completed"]


def test_a_drag_the_planner_refuses_is_reported_and_nothing_moves():
    with SimEnv("throw_away_trash", 1, views=1) as env:
        before = env.scene.world.T_world_obj("trash").copy()
        result = slide_object(env, "trash", (0, 1), 0.30)  # through the bin
        after = env.scene.world.T_world_obj("trash")
    assert not result.done and result.attempts[0].refused is not None and result.executed == ()
    assert np.allclose(before, after)


def test_bad_requests_are_execution_errors():
    with SimEnv("throw_away_trash", 1, views=1) as env:
        with pytest.raises(ExecutionError, match="no movable known object 'nope'"):
            slide_to_edge(env, "nope")
        with pytest.raises(ExecutionError, match="rounds"):
            slide_to_edge(env, "trash", rounds=0)
