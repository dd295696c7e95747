"""Tolerant parsing: a table of malformed answers and what each becomes."""

from __future__ import annotations

import pytest

from tests.vlm.helpers import image, target
from zerodex.vlm.coords import ADAPTERS
from zerodex.vlm.errors import VLMAnswerError
from zerodex.vlm.parsing import (
    extract_json,
    parse_answer,
    parse_answer_or_raise,
    reask_text,
)
from zerodex.vlm.queries import GraspAffordanceQuery, ViewPointsQuery

Q = ViewPointsQuery(instruction="x", images=(image(w=64, h=48),), targets=(target("a"),))
OK = [100.0, 200.0]

# raw text -> expected point of "a" (a list, None for a valid null) or a fragment of the problem
TABLE = [
    ('{"points": [{"name": "a", "point": [100, 200]}]}', OK),
    ('```json\n{"points": [{"name": "a", "point": [100, 200]}]}\n```', OK),
    ('Here is the answer:\n```\n{"points": [{"name": "a", "point": [100, 200]}]}\n```\nHope it helps.', OK),
    ('Sure. {"points": [{"name": "a", "point": [100, 200]}]} Anything else?', OK),
    ('{"points": [{"name": "a", "point": [100, 200],},],}', OK),  # trailing commas
    ("{'points': [{'name': 'a', 'point': [100, 200]}]}", OK),  # single quotes
    ('{"points": [{"name": "a", "point": [100, 200]}', OK),  # cut off after the point
    ('{"points": [{"name": "a", "point": [100, 200]}]} {"extra": 1}', OK),  # second object ignored
    ('Points are [y, x] in 0..1000: {"points": [{"name": "a", "point": [100, 200]}]}', OK),  # brackets in prose
    ('As asked (see [1]), {"points": [{"name": "a", "point": [100, 200]}]}', OK),  # a JSON-like list in prose
    ('[{"name": "a", "point": [100, 200]}]', OK),  # bare list of points
    ('{"points": {"a": [100, 200]}}', OK),  # name -> point mapping
    ('[{"point": [100, 200], "label": "a"}]', OK),  # Gemini-style label instead of name
    ('{"points": [{"name": "a", "point": null}]}', None),
    ('{"points": [{"name": "a", "point": [100, 20', "at least 2 items"),  # cut inside a number: not trusted
    ("", "empty"),
    ("I cannot see a broom in this image.", "no JSON"),
    ('{"points": [{"name": "a", "point": [1200, 200]}]}', "less than or equal to 1000"),
    ('{"points": [{"name": "a", "point": [100]}]}', "at least 2 items"),
    ('{"points": [{"name": "a", "point": "top left"}]}', "valid list"),
    ('{"points": [{"name": "b", "point": [1, 2]}]}', "missing for ['a']"),
    ('{"points": [{"name": "a", "point": [1, 2]}, {"name": "a", "point": [3, 4]}]}', "repeat"),
    ('{"answer": "yes"}', "points: field is missing"),
    ("42", "must be a JSON object"),
]


@pytest.mark.parametrize("raw,expected", TABLE)
def test_malformed_answer_table(raw, expected):
    outcome = parse_answer(Q, raw)
    if isinstance(expected, str):
        assert outcome.answer is None
        assert any(expected in p for p in outcome.problems), outcome.problems
    else:
        assert outcome.answer is not None, outcome.problems
        assert outcome.answer.by_name()["a"] == expected


def test_adapter_applies_before_validation():
    raw = '{"points": [{"name": "a", "point": [31.5, 11.5]}]}'  # qwen2.5-vl: [x, y] pixels of 64x48
    outcome = parse_answer(Q, raw, adapter=ADAPTERS["qwen2.5-vl"], image_size_px=(64, 48))
    assert outcome.answer.by_name()["a"] == pytest.approx([250.0, 500.0])


def test_box_with_swapped_corners_is_sorted_and_short_box_rejected():
    q = GraspAffordanceQuery(instruction="x", images=(image(),), object_description="mug", part_description="handle")
    outcome = parse_answer(q, '{"description": "h", "point": [5, 5], "box_2d": [500, 10, 100, 20]}')
    assert outcome.answer.box_2d == [100.0, 10.0, 500.0, 20.0]
    outcome = parse_answer(q, '{"description": "h", "point": [5, 5], "box_2d": [500, 10, 100]}')
    assert outcome.answer is None and any("box_2d" in p for p in outcome.problems)
    outcome = parse_answer(q, '{"description": "h", "point": [5, 5], "box_2d": null}')
    assert outcome.answer is None and any("both" in p for p in outcome.problems)


def test_parse_or_raise_keeps_the_raw_text():
    with pytest.raises(VLMAnswerError) as info:
        parse_answer_or_raise(Q, "no json here")
    assert info.value.raw_text == "no json here" and info.value.kind == "view_points" and info.value.problems


def test_extract_json_and_reask_text():
    assert extract_json('noise ```json\n[1, 2]\n``` more') == ([1, 2], None)
    assert extract_json("   ")[1] == "the answer is empty"
    text = reask_text(("points missing for ['a']",))
    assert "points missing for ['a']" in text and "JSON" in text
