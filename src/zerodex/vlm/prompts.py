"""Prompt templates (package data, one versioned file per query kind) and their rendering.

Each file `zerodex/vlm/templates/<kind>.txt` starts with a `version: N` line and a `---` line;
the rest is the body, with `$name` placeholders (string.Template) filled from the query's
fields. Every body states the coordinate convention (`$coordinates`, the adapter's sentence; our
[y, x] 0..1000 unless the backend's model speaks another) and the exact JSON schema of the answer
(`$schema`). Bump a file's version whenever its wording changes: the version is part of the
response cache's key, together with the rendered text.
"""

from __future__ import annotations

import functools
import string
from dataclasses import dataclass
from importlib import resources
from typing import Any

from zerodex.vlm.coords import ADAPTERS, CoordinateAdapter
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.queries import (
    GraspAffordanceQuery,
    LongHorizonQuery,
    PointTarget,
    RayVoteQuery,
    ReferencePointsQuery,
    RolesPlanQuery,
    ViewPointsQuery,
    VLMQuery,
)
from zerodex.vlm.schema import answer_schema, schema_text

_NO_COORDS = (
    "No image coordinates are asked for in this answer (where this system asks for them, a point is [y, x] "
    "normalized to 0..1000 over the image)."
)


@dataclass(frozen=True)
class PromptTemplate:
    """One template file: its kind, version and body."""

    kind: str
    version: int
    body: str

    @property
    def tag(self) -> str:
        """'kind@version', e.g. 'view_points@1'."""
        return f"{self.kind}@{self.version}"


@dataclass(frozen=True)
class RenderedPrompt:
    """A prompt ready to send: text, the template it came from, and the answer's JSON schema."""

    kind: str
    template_tag: str
    text: str
    schema: dict[str, Any]


@functools.cache
def load_template(kind: str) -> PromptTemplate:
    """The template for query kind `kind`; `VLMConfigError` if the file is missing or malformed."""
    try:
        raw = resources.files("zerodex.vlm").joinpath("templates", f"{kind}.txt").read_text(encoding="utf-8")
    except (FileNotFoundError, OSError):
        raise VLMConfigError(f"no prompt template for query kind {kind!r} (zerodex/vlm/templates/{kind}.txt)") from None
    head, sep, body = raw.partition("\n---\n")
    if not sep or not head.startswith("version:"):
        raise VLMConfigError(f"templates/{kind}.txt: must start with 'version: N' and a '---' line")
    try:
        version = int(head.split(":", 1)[1].strip())
    except ValueError:
        raise VLMConfigError(f"templates/{kind}.txt: version must be an integer, got {head!r}") from None
    return PromptTemplate(kind=kind, version=version, body=body.strip() + "\n")


def render_prompt(
    query: VLMQuery,
    *,
    adapter: CoordinateAdapter | None = None,
    image_size_px: tuple[int, int] | None = None,
    strict_schema: bool = False,
) -> RenderedPrompt:
    """Render the template of `query.kind` with the query's fields.

    `adapter` sets the coordinate convention the model is told (default: ours, "yx1000");
    `image_size_px` (width, height) is the size of the single image as sent, needed by pixel
    conventions; `strict_schema` renders the schema in OpenAI's strict form.
    """
    adapter = adapter or ADAPTERS["yx1000"]
    template = load_template(query.kind)
    schema = answer_schema(query.answer_type, strict=strict_schema, ranges=adapter.native)
    size = image_size_px or (query.images[0].width, query.images[0].height)
    fields: dict[str, str] = {
        "instruction": query.instruction.strip(),
        "views": ", ".join(f'"{v}"' for v in query.view_names),
        "view": query.view,
        "schema": schema_text(schema),
        "coordinates": adapter.convention(*size) if _has_coords(query) else _NO_COORDS,
    }
    fields.update(_kind_fields(query, adapter, image_size_px))
    try:
        text = string.Template(template.body).substitute(fields)
    except (KeyError, ValueError) as exc:
        raise VLMConfigError(f"templates/{query.kind}.txt: placeholder {exc} has no value") from None
    return RenderedPrompt(kind=query.kind, template_tag=template.tag, text=text, schema=schema)


def _camera_phrase(view: str | None) -> str:
    return f'camera "{view}"' if view else "another camera"


def _has_coords(query: VLMQuery) -> bool:
    return isinstance(query, (ReferencePointsQuery, ViewPointsQuery, GraspAffordanceQuery, RayVoteQuery))


def _targets_text(targets: tuple[PointTarget, ...]) -> str:
    return "\n".join(f"- {t.name} (step {t.step_index}, {t.label}): {t.description}" for t in targets)


def _kind_fields(
    query: VLMQuery, adapter: CoordinateAdapter | None = None, image_size_px: tuple[int, int] | None = None
) -> dict[str, str]:
    own = getattr(query, "prompt_fields", None)
    if callable(own):  # queries defined beside this module (zerodex.vlm.long_horizon) render their own fields
        return own()
    if isinstance(query, RolesPlanQuery):
        return {"recipes": ", ".join(query.recipes) if query.recipes else "(none known; use null)"}
    if isinstance(query, ReferencePointsQuery):
        return {"targets": _targets_text(query.targets)}
    if isinstance(query, ViewPointsQuery):
        return {"targets": _targets_text(query.targets), "reference_camera": _camera_phrase(query.reference_view)}
    if isinstance(query, RayVoteQuery):
        rule = (
            'First write in "reasoning" one or two sentences on which markers lie on the surface of the part to '
            "grasp and which are in front of it or behind it; then give the numbers."
            if query.needs_reasoning
            else 'Keep "reasoning" to one short sentence or leave it empty.'
        )
        return {
            "reference_camera": _camera_phrase(query.reference_view),
            "target_description": query.target.description,
            "label": query.target.label,
            "marker_list": ", ".join(str(i) for i in query.candidate_indices),
            "top_m": str(query.top_m),
            "reasoning_rule": rule,
        }
    if isinstance(query, GraspAffordanceQuery):
        hint = ""
        if query.hint_yx_1000 is not None:
            adapter = adapter or ADAPTERS["yx1000"]
            size = image_size_px or (query.images[0].width, query.images[0].height)
            native = [round(v, 1) for v in adapter.yx1000_to_point(list(query.hint_yx_1000), *size)]
            hint = (
                f"\nThe grasp point found from all cameras projects to {native} on this image (same coordinate "
                "convention as below): the region you box should contain it or lie right around it.\n"
            )
        return {"object_description": query.object_description, "part_description": query.part_description, "hint": hint}
    if isinstance(query, LongHorizonQuery):
        phase = (
            "You are planning: nothing has been attempted yet. Split the overall task into its queue of subtasks."
            if query.phase == "plan"
            else "You are verifying: a subtask was just attempted. Judge from the images whether it succeeded and decide what comes next."
        )
        return {
            "phase_text": phase,
            "completed": "; ".join(query.completed) if query.completed else "none",
            "current_task": query.current_task or "none",
            "retries_used": str(query.retries_used),
            "retry_budget": str(query.retry_budget),
        }
    return {}
