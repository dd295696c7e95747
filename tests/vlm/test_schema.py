"""Answer schemas: self-contained, and in strict form for OpenAI structured outputs."""

from __future__ import annotations

import json

from zerodex.vlm.queries import QUERY_TYPES, GraspAffordanceAnswer, RayVoteAnswer
from zerodex.vlm.schema import answer_schema


def _objects(node):
    if isinstance(node, dict):
        if node.get("type") == "object":
            yield node
        for v in node.values():
            yield from _objects(v)
    elif isinstance(node, list):
        for v in node:
            yield from _objects(v)


def test_schemas_have_no_refs_or_titles():
    for cls in QUERY_TYPES.values():
        text = json.dumps(answer_schema(cls.answer_type))
        assert "$ref" not in text and "$defs" not in text and '"title"' not in text


def test_strict_schema_requires_every_property_and_forbids_extras():
    for cls in QUERY_TYPES.values():
        for obj in _objects(answer_schema(cls.answer_type, strict=True)):
            assert obj["additionalProperties"] is False
            assert sorted(obj["required"]) == sorted(obj["properties"])
    assert "reasoning" in answer_schema(RayVoteAnswer, strict=True)["required"]


def test_ranges_can_be_dropped_and_copies_are_independent():
    with_ranges = json.dumps(answer_schema(GraspAffordanceAnswer))
    assert '"maximum": 1000.0' in with_ranges
    assert "maximum" not in json.dumps(answer_schema(GraspAffordanceAnswer, ranges=False))
    a = answer_schema(GraspAffordanceAnswer)
    a["properties"].clear()
    assert answer_schema(GraspAffordanceAnswer)["properties"]
