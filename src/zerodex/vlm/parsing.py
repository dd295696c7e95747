"""Tolerant parsing of a model's raw text into a validated answer, or a list of what is wrong.

Steps, each tried only when the previous one fails:
  1. the text of the first fenced block (```json ... ``` or ``` ... ```) if there is one,
     otherwise the whole text, parsed as strict JSON;
  2. the spans from the first '{' to the last '}' and from the first '[' to the last ']': prose
     around the JSON; failing that, the first complete JSON value starting at that bracket; when
     both spans give a value, an object (or a list of objects) wins, so brackets in the prose
     ("[y, x]") do not hide the answer;
  3. json-repair on those spans (from the bracket to the end when no closing one exists):
     trailing commas, single quotes, comments, unquoted keys, output cut off mid-way.
Then the shape is normalized (a one-element list around the object is unwrapped; for points, a
bare list becomes {"points": [...]}, a name -> point mapping becomes the list, and an entry's
"label" stands in for a missing "name", as Gemini tends to write), the backend's coordinate adapter converts points and
boxes to [y, x] 0..1000, the answer model validates types and ranges, and the query checks
what only it knows (`query.answer_problems`). The problems are written so that they can be sent
back to the model in a re-ask.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from zerodex.vlm.coords import ADAPTERS, CoordinateAdapter, convert_answer_coords
from zerodex.vlm.errors import VLMAnswerError
from zerodex.vlm.queries import PointsAnswer, VLMAnswer, VLMQuery

_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_-]*)[ \t]*\n?(.*?)(?:```|$)", re.DOTALL)
_MAX_PROBLEMS = 8


@dataclass(frozen=True)
class ParseOutcome:
    """The parsed answer (None on failure), what was wrong, and the JSON value found (if any)."""

    answer: VLMAnswer | None
    problems: tuple[str, ...]
    data: Any = None

    @property
    def ok(self) -> bool:
        return self.answer is not None


def extract_json(text: str) -> tuple[Any, str | None]:
    """(value, None) for the JSON value found in `text`, or (None, reason) when there is none."""
    if text is None or not text.strip():
        return None, "the answer is empty"
    candidates: list[str] = []
    fence = _FENCE.search(text)
    if fence and fence.group(2).strip():
        candidates.append(fence.group(2).strip())
    candidates.append(text.strip())
    for cand in candidates:
        try:
            return json.loads(cand), None
        except ValueError:
            pass
    for cand in candidates:
        # a span from the first '{' and one from the first '[': prose before the JSON may hold a
        # bracket ("points are [y, x]: {...}"), so a value with an answer's shape is preferred
        spans = _bracket_spans(cand)
        found: list[Any] = []
        for span in spans:
            value = _strict_value(span)
            if value is not None:
                found.append(value[0])
        if found and _answer_shaped(found[0]) and _strict_value(spans[0]) is not None:
            return found[0], None
        # the earliest span did not parse strictly (a broken object whose inner '[...]' did):
        # each span strict or repaired, in order, the first answer-shaped one wins
        ordered = [v for v in ((_strict_value(sp) or (_repair(sp),))[0] for sp in spans) if v is not None]
        shaped = [v for v in ordered if _answer_shaped(v)]
        if shaped:
            return shaped[0], None
        if found:
            return found[0], None
        if ordered:
            return ordered[0], None
    return None, "no JSON object found in the answer"


def parse_answer(
    query: VLMQuery,
    text: str,
    *,
    adapter: CoordinateAdapter | None = None,
    image_size_px: tuple[int, int] | None = None,
) -> ParseOutcome:
    """Parse `text` as the answer to `query` (see the module docstring). Never raises."""
    adapter = adapter or ADAPTERS["yx1000"]
    data, reason = extract_json(text)
    if reason is not None:
        return ParseOutcome(None, (reason,))
    data = _normalize_shape(query, data)
    if not isinstance(data, dict):
        return ParseOutcome(None, (f"the answer must be a JSON object, got {type(data).__name__}",), data)
    size = image_size_px or (query.images[0].width, query.images[0].height)
    data = convert_answer_coords(data, adapter, *size)
    try:
        answer = query.answer_type.model_validate(data)
    except ValidationError as exc:
        problems = [_describe(err) for err in exc.errors()[:_MAX_PROBLEMS]]
        return ParseOutcome(None, tuple(problems), data)
    problems = query.answer_problems(answer)
    if problems:
        return ParseOutcome(None, tuple(problems), data)
    return ParseOutcome(answer, (), data)


def parse_answer_or_raise(query: VLMQuery, text: str, **kwargs: Any) -> VLMAnswer:
    """`parse_answer`, raising `VLMAnswerError` (with the raw text) on failure."""
    outcome = parse_answer(query, text, **kwargs)
    if outcome.answer is None:
        raise VLMAnswerError(
            f"{query.kind} answer is unusable: " + "; ".join(outcome.problems),
            raw_text=text,
            kind=query.kind,
            problems=outcome.problems,
        )
    return outcome.answer


def reask_text(problems: tuple[str, ...]) -> str:
    """The follow-up message of a re-ask: what was wrong and what to send instead."""
    lines = "\n".join(f"- {p}" for p in problems)
    return (
        "Your previous reply could not be used, for these reasons:\n"
        f"{lines}\n"
        "Reply again with one corrected JSON object that follows the schema exactly, and nothing else."
    )


def _bracket_spans(text: str) -> list[str]:
    """From the first '{' and from the first '[' (earlier one first) to the last matching closer."""
    spans = []
    for start in sorted(i for i in (text.find("{"), text.find("[")) if i >= 0):
        close = "}" if text[start] == "{" else "]"
        end = text.rfind(close)
        spans.append(text[start : end + 1] if end > start else text[start:])
    return spans


def _strict_value(span: str) -> tuple[Any] | None:
    """(value,) of the span as strict JSON, else of its first complete value; None if neither parses."""
    try:
        return (json.loads(span),)
    except ValueError:
        pass
    try:  # the first complete value, ignoring whatever follows it
        return (json.JSONDecoder().raw_decode(span)[0],)
    except ValueError:
        return None


def _answer_shaped(value: Any) -> bool:
    """True for what an answer can be: an object, or a non-empty list of objects."""
    return isinstance(value, dict) or (isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value))


def _repair(span: str) -> Any:
    if _truncated(span):
        # output cut off: a number at the very end may be incomplete ("[10, 2" of "[10, 250]"), drop it
        span = _TRAILING_NUMBER.sub("", span)
    try:
        import json_repair

        value = json_repair.loads(span)
    except Exception:  # json-repair gives up in various ways on garbage
        return None
    if isinstance(value, (dict, list)) and value:
        return value
    return None


_TRAILING_NUMBER = re.compile(r"[-+0-9.eE]+\s*$")


def _truncated(span: str) -> bool:
    """True when brackets outside strings do not balance (the text stops inside the value)."""
    depth = 0
    in_str = False
    quote = ""
    escaped = False
    for ch in span:
        if in_str:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == quote:
                in_str = False
        elif ch in "\"'":
            in_str, quote = True, ch
        elif ch in "{[":
            depth += 1
        elif ch in "}]":
            depth -= 1
    return depth > 0 or in_str


def _normalize_shape(query: VLMQuery, data: Any) -> Any:
    if isinstance(data, list) and len(data) == 1 and isinstance(data[0], dict) and query.answer_type is not PointsAnswer:
        return data[0]
    if query.answer_type is not PointsAnswer:
        return data
    if isinstance(data, list) and all(isinstance(d, dict) for d in data):
        data = {"points": data}
    if isinstance(data, dict) and isinstance(data.get("points"), dict):
        # {"points": {"name": [y, x], ...}}: a mapping instead of a list
        data = {**data, "points": [{"name": k, "point": v} for k, v in data["points"].items()]}
    if isinstance(data, dict) and isinstance(data.get("points"), list):
        # Gemini's habit: {"point": [y, x], "label": "..."} entries
        data = {**data, "points": [
            {**p, "name": p["label"]} if isinstance(p, dict) and "name" not in p and isinstance(p.get("label"), str) else p
            for p in data["points"]
        ]}
    return data


def _describe(err: Any) -> str:
    loc = ".".join(str(p) for p in err.get("loc", ())) or "answer"
    msg = err.get("msg", "invalid")
    value = err.get("input")
    shown = json.dumps(value)[:80] if _jsonable(value) else repr(value)[:80]
    if err.get("type") == "missing":
        return f"{loc}: field is missing"
    return f"{loc}: {msg} (got {shown})"


def _jsonable(value: Any) -> bool:
    try:
        json.dumps(value)
        return True
    except (TypeError, ValueError):
        return False
