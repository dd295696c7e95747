"""Robot-side evidence of an attempt: what the robot knows without the verifier."""

from types import SimpleNamespace

import numpy as np
import trimesh

from zerodex.env import ExecutionReport, RobotState
from zerodex.execution.pipeline import EpisodeReport
from zerodex.execution.verification import assess_attempt
from zerodex.known_objects import KnownObject


def _obj(name, extents, centre, fixed=False):
    T = np.eye(4)
    T[:3, 3] = centre
    return KnownObject(name, name, trimesh.creation.box(extents), T, fixed=fixed)


def _completed_pick(end_world):
    T = np.tile(np.eye(4), (2, 1, 1))
    T[-1, :3, 3] = end_world
    values = {"grounding": SimpleNamespace(manipulated_object="fruit", mode="pick"),
              "trajectory": SimpleNamespace(kind="transfer", T_world_obj=T)}
    state = RobotState(np.zeros(7), np.zeros(6), np.zeros(6))
    rep = ExecutionReport(True, None, None, None, "ok", 0.01, state, True, False, 1.0, 1.0)
    return EpisodeReport("put the fruit in the basket", {**values, "execution": rep}, None, ())


TABLE = _obj("table", (1.2, 0.9, 0.04), (0.0, 0.0, 0.73), fixed=True)      # top at 0.75
BASKET = _obj("basket", (0.30, 0.24, 0.10), (0.30, 0.20, 0.80))            # 0.75 .. 0.85
END = np.array([0.30, 0.20, 0.91])  # released 3 cm above the basket's top (fruit origin 3 cm above its bottom)


def test_a_fruit_that_rolled_inside_the_basket_is_not_off_target():
    before = [TABLE, BASKET, _obj("fruit", (0.06, 0.06, 0.06), (0.0, -0.2, 0.78))]
    rolled = _obj("fruit", (0.06, 0.06, 0.06), (0.42, 0.10, 0.78))  # 15 cm from the planned end, in the basket
    ev = assess_attempt(_completed_pick(END), before, [TABLE, BASKET, rolled])
    assert ev.off_target_m > 0.08
    assert not ev.failed and ev.reasons == ()


def test_a_fruit_beside_the_basket_or_far_from_a_plain_place_is_off_target():
    before = [TABLE, BASKET, _obj("fruit", (0.06, 0.06, 0.06), (0.0, -0.2, 0.78))]
    beside = _obj("fruit", (0.06, 0.06, 0.06), (0.30, 0.40, 0.78))  # fell off the basket's side
    ev = assess_attempt(_completed_pick(END), before, [TABLE, BASKET, beside])
    assert ev.failed and "object_off_target" in ev.reasons
    # placed on the bare table: only the distance counts (the table holds everything)
    end_on_table = np.array([0.0, 0.2, 0.81])
    far = _obj("fruit", (0.06, 0.06, 0.06), (0.0, 0.31, 0.78))
    ev = assess_attempt(_completed_pick(end_on_table), before, [TABLE, BASKET, far])
    assert ev.failed and "object_off_target" in ev.reasons
    near = _obj("fruit", (0.06, 0.06, 0.06), (0.0, 0.25, 0.78))
    assert not assess_attempt(_completed_pick(end_on_table), before, [TABLE, BASKET, near]).failed


def test_an_object_left_where_it_was_has_not_moved():
    fruit = _obj("fruit", (0.06, 0.06, 0.06), (0.0, -0.2, 0.78))
    ev = assess_attempt(_completed_pick(END), [TABLE, BASKET, fruit], [TABLE, BASKET, fruit])
    assert ev.failed and "object_not_moved" in ev.reasons and "object_off_target" in ev.reasons


def test_combine_trusts_a_success_on_an_idle_retry_only_after_a_clean_attempt():
    from zerodex.execution.verification import AttemptEvidence, combine

    idle = AttemptEvidence(True, ("no_execution:no_grasp",), "apple")
    dropped = AttemptEvidence(True, ("no_execution:no_grasp", "grasp_lost_in_carry"), "apple")
    assert combine("succeeded", idle).overruled
    assert not combine("succeeded", idle, ran_clean_before=True).overruled
    assert combine("succeeded", idle, ran_clean_before=True).outcome == "succeeded"
    assert combine("succeeded", dropped, ran_clean_before=True).overruled  # anything beyond not acting still counts
    assert combine("unclear", idle, ran_clean_before=True).outcome == "failed"  # only a plain success is trusted
    assert combine("failed", AttemptEvidence(False, ()), ran_clean_before=True).outcome == "failed"
