"""Queries and answers: construction errors are typed, answers are checked against their query."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from tests.vlm.helpers import image, target
from zerodex.vlm.errors import VLMQueryError
from zerodex.vlm.queries import (
    QUERY_TYPES,
    GraspAffordanceAnswer,
    LocatedPoint,
    LongHorizonAnswer,
    LongHorizonQuery,
    Marker,
    PlanStep,
    PointsAnswer,
    QueryImage,
    RayVoteAnswer,
    RayVoteQuery,
    ReferencePointsQuery,
    RoleObject,
    RolesPlanAnswer,
    RolesPlanQuery,
    ViewDescription,
    ViewPointsQuery,
    point_targets_from_plan,
)


def _plan(need_tool: bool = True) -> RolesPlanAnswer:
    return RolesPlanAnswer(
        view_descriptions=[ViewDescription(view="left", description="a table"), ViewDescription(view="right", description="a bin")],
        need_tool=need_tool,
        tool=RoleObject(name="broom", visible_in=["left"]) if need_tool else None,
        target=RoleObject(name="crumbs", visible_in=["left", "right"]),
        destination=None,
        best_view="left",
        best_view_reason="both visible",
        recipe=None,
        plan=[
            PlanStep(label="grasp", moving_ref_kind="functional tip", moving_ref_description="the bristles", geometric_meaning="the broom handle"),
            PlanStep(label="APPLY_ACTION", moving_ref_kind="FUNCTIONAL_TIP", moving_ref_description="the bristles", geometric_meaning="the crumbs"),
            PlanStep(label="HOLD", moving_ref_kind="FUNCTIONAL_TIP", moving_ref_description="the bristles", geometric_meaning="end"),
        ],
    )


def test_query_image_rejects_wrong_shape_and_dtype_with_typed_error():
    with pytest.raises(VLMQueryError, match="left.*uint8"):
        QueryImage("left", np.zeros((4, 4, 3), np.float32))
    with pytest.raises(VLMQueryError, match="exactly one"):
        QueryImage("left")
    with pytest.raises(VLMQueryError, match="not a readable image"):
        QueryImage("left", encoded=b"not a png")


def test_query_image_hash_depends_on_content_and_is_immutable():
    a, b, c = image(seed=0), image(seed=0), image(seed=1)
    assert a.sha256() == b.sha256() != c.sha256()
    assert not a.pixels.flags.writeable
    with pytest.raises(AttributeError):
        a.view = "x"  # type: ignore[misc]


def test_encoded_image_reports_its_size():
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (30, 20)).save(buf, format="PNG")
    img = QueryImage("cam", encoded=buf.getvalue())
    assert (img.width, img.height) == (30, 20)
    assert img.to_rgb().shape == (20, 30, 3)


def test_bad_query_fields_raise_vlm_query_error_naming_the_kind():
    with pytest.raises(VLMQueryError, match="view_points"):
        ViewPointsQuery(instruction="x", images=(image(),), targets=())
    with pytest.raises(VLMQueryError, match="distinct"):
        RolesPlanQuery(instruction="x", images=(image("a"), image("a")))
    with pytest.raises(VLMQueryError, match="1 image"):
        ReferencePointsQuery(instruction="x", images=(image("a"), image("b")), targets=(target(),))
    with pytest.raises(VLMQueryError, match="unique"):
        RayVoteQuery(instruction="x", images=(image(),), target=target(), markers=(Marker(index=1, yx_1000=[1, 1]),) * 2)


def test_query_kinds_are_registered():
    assert set(QUERY_TYPES) == {"roles_plan", "reference_points", "view_points", "ray_vote", "grasp_affordance", "long_horizon"}


def test_reference_points_forbid_null_but_view_points_allow_it():
    ans = PointsAnswer(points=[LocatedPoint(name="step0_grasp", point=None)])
    ref = ReferencePointsQuery(instruction="x", images=(image(),), targets=(target(),))
    view = ViewPointsQuery(instruction="x", images=(image(),), targets=(target(),))
    assert any("null" in p for p in ref.answer_problems(ans))
    assert view.answer_problems(ans) == []


def test_points_answer_must_name_exactly_the_targets():
    q = ViewPointsQuery(instruction="x", images=(image(),), targets=(target("a"), target("b")))
    problems = q.answer_problems(PointsAnswer(points=[LocatedPoint(name="a", point=[1, 2]), LocatedPoint(name="c", point=[1, 2])]))
    assert any("missing" in p and "'b'" in p for p in problems)
    assert any("not asked" in p and "'c'" in p for p in problems)


def test_points_outside_0_1000_are_rejected():
    with pytest.raises(ValidationError):
        LocatedPoint(name="a", point=[1001, 5])
    with pytest.raises(ValidationError):
        LocatedPoint(name="a", point=[5])


def test_ray_vote_checks_top_m_shown_markers_and_grasp_reasoning():
    markers = tuple(Marker(index=i, yx_1000=[100.0 * i, 500.0]) for i in range(5))
    q = RayVoteQuery(instruction="x", images=(image(),), target=target(), markers=markers, top_m=2)
    assert q.needs_reasoning
    assert q.answer_problems(RayVoteAnswer(reasoning="2 is on the handle", candidates=[2, 3])) == []
    problems = q.answer_problems(RayVoteAnswer(reasoning="", candidates=[2, 9, 2]))
    assert any("top_m" in p for p in problems)
    assert any("[9]" in p for p in problems)
    assert any("repeat" in p for p in problems)
    assert any("reasoning" in p for p in problems)
    q2 = RayVoteQuery(instruction="x", images=(image(),), target=target(label="APPLY_ACTION"), markers=markers)
    assert q2.answer_problems(RayVoteAnswer(candidates=[])) == []


def test_grasp_affordance_box_and_point_go_together_and_boxes_are_ordered():
    GraspAffordanceAnswer(description="handle", point=None, box_2d=None)
    with pytest.raises(ValidationError):
        GraspAffordanceAnswer(description="handle", point=[1, 2], box_2d=None)
    with pytest.raises(ValidationError):
        GraspAffordanceAnswer(description="handle", point=[1, 2], box_2d=[500, 10, 100, 20])


def test_roles_plan_checks_views_roles_and_recipes():
    q = RolesPlanQuery(instruction="sweep", images=(image("left"), image("right")), recipes=("sweep",))
    assert q.answer_problems(_plan()) == []
    bad = _plan().model_copy(update={"best_view": "top", "recipe": "pour", "tool": None})
    problems = q.answer_problems(bad)
    assert any("best_view" in p for p in problems)
    assert any("recipe" in p for p in problems)
    assert any("need_tool" in p for p in problems)


def test_plan_step_labels_are_normalized_and_checked():
    step = _plan().plan[0]
    assert (step.label, step.moving_ref_kind) == ("GRASP", "FUNCTIONAL_TIP")
    with pytest.raises(ValidationError):
        PlanStep(label="JUMP", moving_ref_kind="FUNCTIONAL_TIP", moving_ref_description="x", geometric_meaning="y")


def test_point_targets_from_plan_adds_functional_tip_in_tool_mode():
    names = [t.name for t in point_targets_from_plan(_plan(need_tool=True))]
    assert names == ["step0_grasp", "step0_functional_tip", "step1_apply_action"]
    assert [t.name for t in point_targets_from_plan(_plan(need_tool=False))] == ["step0_grasp", "step1_apply_action"]


def test_long_horizon_decisions_are_checked():
    q = LongHorizonQuery(instruction="tidy", images=(image(),), phase="verify", retries_used=4, retry_budget=4)
    ans = LongHorizonAnswer(scene="s", holding=None, status="failed", tasks=[], decision="Retry")
    assert ans.decision == "retry"
    problems = q.answer_problems(ans)
    assert any("budget" in p for p in problems)
    assert any("at least one" in p for p in q.answer_problems(ans.model_copy(update={"decision": "continue"})))
    assert q.answer_problems(ans.model_copy(update={"decision": "done"})) == []
