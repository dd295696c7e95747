"""Plans from scenario roles, and reading a description back to the surface it names."""

import pytest

from zerodex.sim.sim_vlm.errors import SimVLMError
from zerodex.sim.sim_vlm.plans import (
    describe_surface,
    plan_steps,
    resolve_surface,
    step_geometric_meaning,
)
from zerodex.sim.sim_vlm.truth import TaskTruth

from .sim_vlm_toy import PICK_TASK

TOOL_TASK = TaskTruth(
    instruction="push the box with the mug", mode="tool", tool="mug_0", target="box_0", tip_part="body", final_step="HOLD"
)


def test_pick_plan_is_grasp_waypoint_release_with_target_body_reference():
    steps = plan_steps(PICK_TASK)
    assert [s.label for s in steps] == ["GRASP", "WAYPOINT", "RELEASE"]
    assert {s.moving_ref_kind for s in steps} == {"TARGET_BODY_REF"}
    assert (steps[0].object_name, steps[0].part_name) == ("mug_0", "grasp")
    assert (steps[1].object_name, steps[1].part_name) == ("tray_0", "support")


def test_tool_plan_is_grasp_apply_action_and_the_final_step_with_functional_tip():
    steps = plan_steps(TOOL_TASK)
    assert [s.label for s in steps] == ["GRASP", "APPLY_ACTION", "HOLD"]
    assert {s.moving_ref_kind for s in steps} == {"FUNCTIONAL_TIP"}
    assert (steps[0].object_name, steps[0].part_name) == ("mug_0", "grasp")
    assert (steps[0].moving_object, steps[0].moving_part) == ("mug_0", "body")
    assert (steps[1].object_name, steps[1].part_name) == ("box_0", None)


def test_own_descriptions_read_back_to_the_same_surface(toy_truth):
    for obj in toy_truth.objects.values():
        for part in (None, *obj.parts):
            assert resolve_surface(toy_truth, describe_surface(obj.name, part)) is obj.surface(part)
    for step in plan_steps(PICK_TASK):
        got = resolve_surface(toy_truth, step_geometric_meaning(step))
        assert (got.object_name, got.part_name) == (step.object_name, step.part_name)


def test_untagged_text_matches_object_and_part_names_as_words(toy_truth):
    assert resolve_surface(toy_truth, "the grasp of mug_1").key == "mug_1/grasp"
    assert resolve_surface(toy_truth, "somewhere on tray_0").key == "tray_0"
    assert resolve_surface(toy_truth, "xmug_1 tray_0").key == "tray_0"  # not a word boundary for mug_1


def test_unnamed_text_falls_back_to_the_task_step_with_that_label(toy_truth):
    assert resolve_surface(toy_truth, "the handle", "GRASP", 0).key == "mug_0/grasp"
    assert resolve_surface(toy_truth, "where it goes", "WAYPOINT", 1).key == "tray_0/support"
    assert resolve_surface(toy_truth, "the body", "TARGET_BODY_REF").key == "mug_0"
    with pytest.raises(SimVLMError, match="cannot tell which object part"):
        resolve_surface(toy_truth, "the handle", "APPLY_ACTION")


def test_a_tool_task_that_carries_its_target_into_the_destination_ends_at_a_waypoint_there():
    sweep = TaskTruth(instruction="sweep the box onto the tray with the mug", mode="tool", tool="mug_0", target="box_0",
                      destination="tray_0", place_part="support", tip_part="body", final_step="HOLD",
                      ends_at_destination=True)
    steps = plan_steps(sweep)
    assert [s.label for s in steps] == ["GRASP", "APPLY_ACTION", "WAYPOINT", "HOLD"]
    assert steps[2].moving_ref_kind == "FUNCTIONAL_TIP"
    assert (steps[2].object_name, steps[2].part_name) == ("tray_0", "support")
    assert (steps[3].object_name, steps[3].part_name) == ("tray_0", "support")
    assert step_geometric_meaning(steps[2]).startswith("where the tool's working end finishes")
    # the same roles without the flag (a wok tossed over the stove it stands on): no waypoint
    plain = TaskTruth(instruction="toss", mode="tool", tool="mug_0", target="box_0", destination="tray_0",
                      place_part="support", tip_part="body", final_step="HOLD")
    assert [s.label for s in plan_steps(plain)] == ["GRASP", "APPLY_ACTION", "HOLD"]
