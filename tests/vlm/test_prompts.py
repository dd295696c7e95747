"""Prompt templates: versioned, rendered from the query's fields, stating coordinates and schema."""

from __future__ import annotations

import json

import pytest

from tests.vlm.helpers import image, target
from zerodex.vlm.coords import ADAPTERS
from zerodex.vlm.prompts import load_template, render_prompt
from zerodex.vlm.queries import (
    QUERY_TYPES,
    GraspAffordanceQuery,
    LongHorizonQuery,
    Marker,
    RayVoteQuery,
    ReferencePointsQuery,
    RolesPlanQuery,
    ViewPointsQuery,
)


def _queries():
    t = target()
    return [
        RolesPlanQuery(instruction="sweep the crumbs", images=(image("left"), image("right")), recipes=("sweep",)),
        ReferencePointsQuery(instruction="sweep the crumbs", images=(image(),), targets=(t,)),
        ViewPointsQuery(instruction="sweep the crumbs", images=(image(),), targets=(t,), reference_view="front"),
        RayVoteQuery(instruction="sweep the crumbs", images=(image(),), target=t, markers=(Marker(index=4, yx_1000=[1, 2]), Marker(index=7, yx_1000=[3, 4])), top_m=3),
        GraspAffordanceQuery(instruction="sweep the crumbs", images=(image(),), object_description="the broom", part_description="the handle"),
        LongHorizonQuery(instruction="sweep the crumbs", images=(image("left"), image("right")), phase="verify", completed=("pick broom",)),
    ]


def test_every_kind_has_a_versioned_template():
    for kind in QUERY_TYPES:
        tpl = load_template(kind)
        assert tpl.version >= 1 and tpl.tag == f"{kind}@{tpl.version}"
        assert "$schema" in tpl.body and "$coordinates" in tpl.body and "$instruction" in tpl.body


@pytest.mark.parametrize("query", _queries(), ids=lambda q: q.kind)
def test_rendered_prompt_carries_fields_convention_and_exact_schema(query):
    rendered = render_prompt(query)
    text = rendered.text
    assert "$" not in text.replace("$defs", "")  # every placeholder filled
    assert "sweep the crumbs" in text
    assert json.dumps(rendered.schema, sort_keys=True, separators=(",", ":")) in text
    assert "[y, x]" in text and "0..1000" in text
    for view in query.view_names:
        assert f'"{view}"' in text


def test_query_specific_fields_reach_the_prompt():
    roles, ref, view, ray, grasp, lh = _queries()
    assert "sweep" in render_prompt(roles).text.split("Recipes:")[1]
    assert "step0_grasp (step 0, GRASP): the middle of the broom handle" in render_prompt(ref).text
    assert 'camera "front"' in render_prompt(view).text
    ray_text = render_prompt(ray).text
    assert "4, 7" in ray_text and "up to 3 marker" in ray_text and "reasoning" in ray_text
    assert "the handle" in render_prompt(grasp).text
    assert "pick broom" in render_prompt(lh).text


def test_pixel_adapter_states_the_size_as_sent_and_drops_ranges_from_schema():
    q = _queries()[1]
    text = render_prompt(q, adapter=ADAPTERS["qwen2.5-vl"], image_size_px=(448, 336)).text
    assert "448 pixels wide" in text and "336 pixels high" in text and "[x, y]" in text
    assert '"maximum"' not in text
    assert '"maximum"' in render_prompt(q).text


def test_grasp_hint_is_written_in_the_models_convention():
    q = GraspAffordanceQuery(instruction="x", images=(image(w=64, h=48),), object_description="mug", part_description="handle", hint_yx_1000=[250.0, 750.0])
    assert "[250.0, 750.0]" in render_prompt(q).text
    assert "[75.0, 25.0]" in render_prompt(q, adapter=ADAPTERS["molmo"]).text
    plain = GraspAffordanceQuery(instruction="x", images=(image(),), object_description="mug", part_description="handle")
    assert "projects to" not in render_prompt(plain).text
    assert load_template("grasp_affordance").version == 2
