"""JSON schemas of the answer types, as written into prompts and sent to the APIs.

`answer_schema(answer_type)` is the pydantic schema with every `$ref` inlined and titles
dropped, so that the prompt shows one self-contained object and servers with partial JSON-schema
support (Gemini's response schema, vLLM / SGLang guided decoding) accept it. Options:
`strict=True` makes every object list all its properties as required with
`additionalProperties: false` (OpenAI structured outputs); `ranges=False` drops numeric
minimum / maximum, used when a model answers in its native coordinates (pixels, percent) that
are converted and range-checked afterwards.
"""

from __future__ import annotations

import copy
import functools
import json
from typing import Any

from zerodex.vlm.queries import VLMAnswer


def answer_schema(answer_type: type[VLMAnswer], *, strict: bool = False, ranges: bool = True) -> dict[str, Any]:
    """A self-contained JSON schema (dict, a fresh copy) of `answer_type`."""
    return copy.deepcopy(_answer_schema_cached(answer_type, strict, ranges))


@functools.cache
def _answer_schema_cached(answer_type: type[VLMAnswer], strict: bool, ranges: bool) -> dict[str, Any]:
    raw = answer_type.model_json_schema()
    defs = raw.pop("$defs", {})
    return _clean(raw, defs, strict=strict, ranges=ranges)


def schema_text(schema: dict[str, Any]) -> str:
    """Compact, deterministic JSON text of a schema, for prompts and cache keys."""
    return json.dumps(schema, sort_keys=True, separators=(",", ":"))


def _clean(node: Any, defs: dict[str, Any], *, strict: bool, ranges: bool) -> Any:
    if isinstance(node, list):
        return [_clean(n, defs, strict=strict, ranges=ranges) for n in node]
    if not isinstance(node, dict):
        return node
    if "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[-1]
        merged = copy.deepcopy(defs[name])
        merged.update({k: v for k, v in node.items() if k != "$ref"})
        return _clean(merged, defs, strict=strict, ranges=ranges)
    out: dict[str, Any] = {}
    for key, value in node.items():
        if key in ("title", "default"):
            continue
        if not ranges and key in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
            continue
        if key == "properties":
            out[key] = {k: _clean(v, defs, strict=strict, ranges=ranges) for k, v in value.items()}
        else:
            out[key] = _clean(value, defs, strict=strict, ranges=ranges)
    if out.get("type") == "object" and "properties" in out:
        if strict:
            out["required"] = list(out["properties"].keys())
            out["additionalProperties"] = False
    return out
