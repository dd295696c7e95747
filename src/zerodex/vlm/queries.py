"""Typed VLM queries and answers: one query/answer pair per question the pipeline asks.

Coordinates at this boundary (DESIGN.md): a point is [y, x] normalized to 0..1000 (0 = top/left
edge of the image, 1000 = bottom/right edge), a box is [y1, x1, y2, x2] in the same units with
y1 <= y2 and x1 <= x2. These units do not depend on the image resolution, so an answer stays valid
for the image as captured whatever size the backend sent; backends whose models speak another
format convert in `zerodex.vlm.coords` and nowhere else.

Queries (in-memory, pydantic, frozen) carry three things:
  * `images`: the `QueryImage`s the question needs, each naming the camera (`view`) it came from
    and, for ray voting, `overlay="markers"`;
  * structured context (view names, targets with step labels and semantic descriptions, marker
    indices and positions, top_m, ...) so that a backend that does not read prose (the simulated
    VLM in `zerodex.sim`) can answer from the same query;
  * `instruction`, the user's task, used by the prompt templates (`zerodex.vlm.prompts`).

    kind                 query class              answer class            images
    "roles_plan"         RolesPlanQuery           RolesPlanAnswer         every view
    "reference_points"   ReferencePointsQuery     PointsAnswer (no null)  the reference view
    "view_points"        ViewPointsQuery          PointsAnswer (nulls)    one other view
    "ray_vote"           RayVoteQuery             RayVoteAnswer           one view with markers
    "grasp_affordance"   GraspAffordanceQuery     GraspAffordanceAnswer   one view
    "long_horizon"       LongHorizonQuery         LongHorizonAnswer       every view

Every query class has `answer_type` (the pydantic class its answer parses into) and
`answer_problems(answer) -> list[str]`, the checks that need the query (names asked, marker
indices shown, top_m, views present); an empty list means the answer fits. Answer models validate
ranges and shapes on construction (pydantic); unknown extra keys in a model's JSON are ignored.
"""

from __future__ import annotations

import hashlib
import io
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from zerodex.vlm.errors import VLMQueryError

# --------------------------------------------------------------------------------------------
# Coordinates
# --------------------------------------------------------------------------------------------

Coord1000 = Annotated[float, Field(ge=0.0, le=1000.0)]
#: A point [y, x] in 0..1000.
PointYX = Annotated[list[Coord1000], Field(min_length=2, max_length=2)]
#: A box [y1, x1, y2, x2] in 0..1000, y1 <= y2, x1 <= x2 (checked by the answer models).
BoxYXYX = Annotated[list[Coord1000], Field(min_length=4, max_length=4)]

#: The primitives a plan step can be.
StepLabel = Literal["GRASP", "APPLY_ACTION", "WAYPOINT", "RELEASE", "HOLD"]
STEP_LABELS: tuple[str, ...] = ("GRASP", "APPLY_ACTION", "WAYPOINT", "RELEASE", "HOLD")
#: What moves to a step's point: the tool's functional tip (tool mode) or a reference point on
#: the grasped target's body (pick mode).
MovingRefKind = Literal["FUNCTIONAL_TIP", "TARGET_BODY_REF"]
#: Labels of points to localize: a step label, or FUNCTIONAL_TIP (the second point of a tool grasp).
PointLabel = Literal["GRASP", "FUNCTIONAL_TIP", "TARGET_BODY_REF", "APPLY_ACTION", "WAYPOINT", "RELEASE", "HOLD"]
#: Steps whose plan entry carries a 2D point to localize.
POINT_STEP_LABELS: tuple[str, ...] = ("GRASP", "APPLY_ACTION", "WAYPOINT")
Decision = Literal["continue", "retry", "replan", "done"]


def _check_box(box: list[float] | None, where: str) -> None:
    if box is not None and (box[0] > box[2] or box[1] > box[3]):
        raise ValueError(f"{where}: box [y1, x1, y2, x2] = {box} needs y1 <= y2 and x1 <= x2")


# --------------------------------------------------------------------------------------------
# Images
# --------------------------------------------------------------------------------------------


class QueryImage:
    """One image of a query: the camera it came from, and its pixels or its encoded bytes.

    Exactly one of `pixels` ((H, W, 3) uint8 RGB) or `encoded` (PNG or JPEG bytes) is given.
    `view` is the camera's name in the rig; `overlay` says what was drawn on it (None for a plain
    capture, "markers" for ray-voting candidate markers). Immutable by convention: the pixel
    array is copied and made read-only.
    """

    __slots__ = ("_sha256", "_size", "encoded", "overlay", "pixels", "view")

    def __init__(
        self,
        view: str,
        pixels: np.ndarray | None = None,
        encoded: bytes | None = None,
        overlay: str | None = None,
    ) -> None:
        if not isinstance(view, str) or not view:
            raise VLMQueryError(f"QueryImage: view must be a non-empty camera name, got {view!r}")
        if (pixels is None) == (encoded is None):
            raise VLMQueryError(f"QueryImage '{view}': give exactly one of pixels or encoded bytes")
        size: tuple[int, int]
        if pixels is not None:
            arr = np.asarray(pixels)
            if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8 or arr.shape[0] < 1 or arr.shape[1] < 1:
                raise VLMQueryError(
                    f"QueryImage '{view}': pixels must be (H, W, 3) uint8 RGB, got shape {arr.shape} dtype {arr.dtype}"
                )
            arr = np.ascontiguousarray(arr).copy()
            arr.flags.writeable = False
            size = (int(arr.shape[1]), int(arr.shape[0]))
            object.__setattr__(self, "pixels", arr)
            object.__setattr__(self, "encoded", None)
        else:
            if not isinstance(encoded, (bytes, bytearray)) or len(encoded) == 0:
                raise VLMQueryError(f"QueryImage '{view}': encoded must be non-empty bytes")
            size = _encoded_size(bytes(encoded), view)
            object.__setattr__(self, "pixels", None)
            object.__setattr__(self, "encoded", bytes(encoded))
        object.__setattr__(self, "view", view)
        object.__setattr__(self, "overlay", overlay)
        object.__setattr__(self, "_size", size)
        object.__setattr__(self, "_sha256", None)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("QueryImage is immutable")

    def __repr__(self) -> str:
        src = "pixels" if self.pixels is not None else f"{len(self.encoded or b'')} encoded bytes"
        return f"QueryImage(view={self.view!r}, {self.width}x{self.height}, {src}, overlay={self.overlay!r})"

    @property
    def width(self) -> int:
        return self._size[0]

    @property
    def height(self) -> int:
        return self._size[1]

    def sha256(self) -> str:
        """Hex sha256 of the image content: the encoded bytes, or the pixel bytes with their shape."""
        if self._sha256 is None:
            h = hashlib.sha256()
            if self.encoded is not None:
                h.update(b"encoded:")
                h.update(self.encoded)
            else:
                assert self.pixels is not None
                h.update(f"rgb8:{self.height}x{self.width}:".encode())
                h.update(self.pixels.tobytes())
            object.__setattr__(self, "_sha256", h.hexdigest())
        return self._sha256  # type: ignore[return-value]

    def to_rgb(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB pixels, decoding the encoded bytes if needed."""
        if self.pixels is not None:
            return self.pixels
        from PIL import Image

        try:
            with Image.open(io.BytesIO(self.encoded or b"")) as img:
                return np.asarray(img.convert("RGB"), dtype=np.uint8)
        except Exception as exc:  # PIL raises many types for bad data
            raise VLMQueryError(f"QueryImage '{self.view}': cannot decode image bytes: {exc}") from exc


def _encoded_size(data: bytes, view: str) -> tuple[int, int]:
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as img:
            return int(img.width), int(img.height)
    except Exception as exc:
        raise VLMQueryError(f"QueryImage '{view}': encoded bytes are not a readable image: {exc}") from exc


# --------------------------------------------------------------------------------------------
# Base classes
# --------------------------------------------------------------------------------------------


class VLMAnswer(BaseModel):
    """Base of every answer: frozen, validated on construction, unknown keys ignored."""

    model_config = ConfigDict(frozen=True, extra="ignore")


class VLMQuery(BaseModel):
    """Base of every query. Subclasses set `kind` (a Literal default) and `answer_type`.

    Construction errors are `VLMQueryError`s naming the query kind and the field.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    answer_type: ClassVar[type[VLMAnswer]]
    #: How many images the query needs: an exact count, or None for "one or more".
    image_count: ClassVar[int | None] = 1

    kind: str
    instruction: str = Field(min_length=1, description="The user's task in natural language.")
    images: tuple[QueryImage, ...]

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            kind = type(self).model_fields["kind"].default
            problems = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors())
            raise VLMQueryError(f"{kind} query: {problems}") from None

    @field_validator("images")
    @classmethod
    def _check_images(cls, images: tuple[QueryImage, ...]) -> tuple[QueryImage, ...]:
        if len(images) == 0:
            raise ValueError("a query needs at least one image")
        if cls.image_count is not None and len(images) != cls.image_count:
            raise ValueError(f"this query takes {cls.image_count} image(s), got {len(images)}")
        views = [img.view for img in images]
        if len(set(views)) != len(views):
            raise ValueError(f"image views must be distinct, got {views}")
        return images

    @property
    def view_names(self) -> tuple[str, ...]:
        """Camera names of the images, in order."""
        return tuple(img.view for img in self.images)

    @property
    def view(self) -> str:
        """The camera name of a single-image query (the first image's view otherwise)."""
        return self.images[0].view

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        """What is wrong with `answer` for this query; empty when it fits."""
        if not isinstance(answer, self.answer_type):
            return [f"expected a {self.answer_type.__name__}, got {type(answer).__name__}"]
        return []


# --------------------------------------------------------------------------------------------
# (a) roles and plan
# --------------------------------------------------------------------------------------------


class ViewDescription(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore")
    view: str = Field(description="Camera name, exactly as given.")
    description: str = Field(description="What this view shows, in one or two sentences.")


class RoleObject(BaseModel):
    """An object playing a role (tool, target or destination) and the views it is visible in."""

    model_config = ConfigDict(frozen=True, extra="ignore")
    name: str = Field(min_length=1, description="Short noun phrase naming the object.")
    visible_in: list[str] = Field(description="Camera names in which the object is visible.")


class PlanStep(BaseModel):
    """One primitive of the plan.

    `label`: the primitive; `moving_ref_kind`: what is brought to the step's point (the tool's
    functional tip in tool mode, a reference point on the target's body in pick mode);
    `moving_ref_description`: that moving point in words; `geometric_meaning`: what the step's
    2D point is on the image (the semantic description later localized).
    """

    model_config = ConfigDict(frozen=True, extra="ignore")
    label: StepLabel
    moving_ref_kind: MovingRefKind
    moving_ref_description: str
    geometric_meaning: str

    @field_validator("label", "moving_ref_kind", mode="before")
    @classmethod
    def _upper(cls, value: Any) -> Any:
        return value.strip().upper().replace(" ", "_") if isinstance(value, str) else value


class RolesPlanAnswer(VLMAnswer):
    view_descriptions: list[ViewDescription]
    need_tool: bool
    tool: RoleObject | None
    target: RoleObject | None
    destination: RoleObject | None
    best_view: str
    best_view_reason: str
    recipe: str | None = Field(description="Name of a known skill recipe, or null.")
    plan: list[PlanStep] = Field(min_length=1)


class RolesPlanQuery(VLMQuery):
    """Describe every view, name tool / target / destination, pick the reference view, plan.

    Context: `view_names` (from the images), `recipes` (names the model may choose from).
    """

    answer_type: ClassVar[type[VLMAnswer]] = RolesPlanAnswer
    image_count: ClassVar[int | None] = None
    kind: Literal["roles_plan"] = "roles_plan"
    recipes: tuple[str, ...] = ()

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        problems = super().answer_problems(answer)
        if problems:
            return problems
        assert isinstance(answer, RolesPlanAnswer)
        views = set(self.view_names)
        described = [d.view for d in answer.view_descriptions]
        if sorted(described) != sorted(views):
            problems.append(f"view_descriptions must describe each of {sorted(views)} once, got {described}")
        if answer.best_view not in views:
            problems.append(f"best_view {answer.best_view!r} is not one of {sorted(views)}")
        for role in ("tool", "target", "destination"):
            obj = getattr(answer, role)
            if obj is not None:
                unknown = [v for v in obj.visible_in if v not in views]
                if unknown:
                    problems.append(f"{role}.visible_in names unknown views {unknown}")
        if answer.need_tool and answer.tool is None:
            problems.append("need_tool is true but tool is null")
        if answer.target is None:
            problems.append("target must not be null")
        if self.recipes and answer.recipe is not None and answer.recipe not in self.recipes:
            problems.append(f"recipe {answer.recipe!r} is not one of {list(self.recipes)} (or null)")
        return problems


# --------------------------------------------------------------------------------------------
# (b, c) point localization
# --------------------------------------------------------------------------------------------


class PointTarget(BaseModel):
    """A semantic point to localize: a unique `name`, the plan step it belongs to, its label
    (a step label, or FUNCTIONAL_TIP for the tool-grasp's second point) and its description."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    step_index: int = Field(ge=0)
    label: PointLabel
    description: str = Field(min_length=1)


class LocatedPoint(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore")
    name: str
    point: PointYX | None = Field(description="The point in the stated coordinate convention, or null when not visible.")


class PointsAnswer(VLMAnswer):
    """Points for the query's targets, one entry per target name (any order)."""

    points: list[LocatedPoint]

    def by_name(self) -> dict[str, list[float] | None]:
        return {p.name: p.point for p in self.points}


def _points_problems(targets: tuple[PointTarget, ...], answer: PointsAnswer, allow_null: bool) -> list[str]:
    problems: list[str] = []
    asked = [t.name for t in targets]
    got = [p.name for p in answer.points]
    if len(set(got)) != len(got):
        problems.append(f"point names repeat: {got}")
    missing = [n for n in asked if n not in got]
    extra = [n for n in got if n not in asked]
    if missing:
        problems.append(f"points missing for {missing}")
    if extra:
        problems.append(f"points given for names that were not asked: {extra}")
    if not allow_null:
        nulls = [p.name for p in answer.points if p.point is None]
        if nulls:
            problems.append(f"points must not be null on the reference view, got null for {nulls}")
    return problems


def _unique_targets(targets: tuple[PointTarget, ...]) -> tuple[PointTarget, ...]:
    if len(targets) == 0:
        raise ValueError("at least one target is needed")
    names = [t.name for t in targets]
    if len(set(names)) != len(names):
        raise ValueError(f"target names must be unique, got {names}")
    return targets


class ReferencePointsQuery(VLMQuery):
    """Place every target's point on the reference view (no nulls allowed)."""

    answer_type: ClassVar[type[VLMAnswer]] = PointsAnswer
    kind: Literal["reference_points"] = "reference_points"
    targets: tuple[PointTarget, ...]

    @field_validator("targets")
    @classmethod
    def _check_targets(cls, targets: tuple[PointTarget, ...]) -> tuple[PointTarget, ...]:
        return _unique_targets(targets)

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        return super().answer_problems(answer) or _points_problems(self.targets, answer, allow_null=False)  # type: ignore[arg-type]


class ViewPointsQuery(VLMQuery):
    """Place the same targets on one other view; null where occluded or out of frame.

    `reference_view` names the view the targets were first located on (context only).
    """

    answer_type: ClassVar[type[VLMAnswer]] = PointsAnswer
    kind: Literal["view_points"] = "view_points"
    targets: tuple[PointTarget, ...]
    reference_view: str | None = None

    @field_validator("targets")
    @classmethod
    def _check_targets(cls, targets: tuple[PointTarget, ...]) -> tuple[PointTarget, ...]:
        return _unique_targets(targets)

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        return super().answer_problems(answer) or _points_problems(self.targets, answer, allow_null=True)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# (d) ray voting
# --------------------------------------------------------------------------------------------


class Marker(BaseModel):
    """A numbered candidate marker drawn on the image: its candidate index and where it is drawn."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    index: int = Field(ge=0)
    yx_1000: PointYX


class RayVoteAnswer(VLMAnswer):
    reasoning: str = Field(default="", description="Short reasoning (required for GRASP points).")
    candidates: list[int] = Field(description="Up to top_m marker indices, best first; empty if none fits.")


class RayVoteQuery(VLMQuery):
    """Pick, on one view showing numbered markers (candidate depths along the reference ray),
    up to `top_m` marker indices that lie on `target`, best first. The image should have
    `overlay="markers"`; `markers` lists the candidate indices drawn and where."""

    answer_type: ClassVar[type[VLMAnswer]] = RayVoteAnswer
    kind: Literal["ray_vote"] = "ray_vote"
    target: PointTarget
    markers: tuple[Marker, ...] = Field(min_length=1)
    top_m: int = Field(default=3, ge=1)
    reference_view: str | None = None

    @field_validator("markers")
    @classmethod
    def _unique_markers(cls, markers: tuple[Marker, ...]) -> tuple[Marker, ...]:
        idx = [m.index for m in markers]
        if len(set(idx)) != len(idx):
            raise ValueError(f"marker indices must be unique, got {idx}")
        return markers

    @property
    def candidate_indices(self) -> tuple[int, ...]:
        return tuple(m.index for m in self.markers)

    @property
    def needs_reasoning(self) -> bool:
        return self.target.label == "GRASP"

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        problems = super().answer_problems(answer)
        if problems:
            return problems
        assert isinstance(answer, RayVoteAnswer)
        if len(answer.candidates) > self.top_m:
            problems.append(f"at most top_m={self.top_m} candidates, got {len(answer.candidates)}")
        if len(set(answer.candidates)) != len(answer.candidates):
            problems.append(f"candidates repeat: {answer.candidates}")
        shown = set(self.candidate_indices)
        unknown = [c for c in answer.candidates if c not in shown]
        if unknown:
            problems.append(f"candidates {unknown} are not among the markers shown {sorted(shown)}")
        if self.needs_reasoning and not answer.reasoning.strip():
            problems.append("reasoning must be given for a GRASP point")
        return problems


# --------------------------------------------------------------------------------------------
# (e) grasp affordance
# --------------------------------------------------------------------------------------------


class GraspAffordanceAnswer(VLMAnswer):
    description: str = Field(description="The graspable region in words.")
    point: PointYX | None = Field(description="Best grasp point in the stated coordinate convention, null if not visible.")
    box_2d: BoxYXYX | None = Field(description="Box around the grasp region in the stated coordinate convention, null if not visible.")

    @model_validator(mode="after")
    def _consistent(self) -> GraspAffordanceAnswer:
        if (self.point is None) != (self.box_2d is None):
            raise ValueError("point and box_2d must both be given or both be null")
        _check_box(self.box_2d, "box_2d")
        return self


class GraspAffordanceQuery(VLMQuery):
    """Box the region of `object_description` the hand should hold (`part_description`, e.g.
    "the handle"), with a grasp point, on one view; `hint_yx_1000` conditions it on the projected
    lifted grasp point."""

    answer_type: ClassVar[type[VLMAnswer]] = GraspAffordanceAnswer
    kind: Literal["grasp_affordance"] = "grasp_affordance"
    object_description: str = Field(min_length=1)
    part_description: str = Field(min_length=1)
    #: Where the already-lifted grasp point projects on this view ([y, x] 0..1000), or None when the
    #: boxes are asked from the plan alone; the model is told the region lies around it.
    hint_yx_1000: PointYX | None = None


# --------------------------------------------------------------------------------------------
# (f) long horizon
# --------------------------------------------------------------------------------------------


class LongHorizonAnswer(VLMAnswer):
    scene: str = Field(description="What the views show now.")
    holding: str | None = Field(description="What the hand holds, or null.")
    status: str = Field(description="Outcome of the last subtask, or 'not started'.")
    tasks: list[str] = Field(description="Remaining subtasks in order, each a short instruction.")
    decision: Decision

    @field_validator("decision", mode="before")
    @classmethod
    def _lower(cls, value: Any) -> Any:
        return value.strip().lower() if isinstance(value, str) else value


class LongHorizonQuery(VLMQuery):
    """Plan the queue of subtasks (`phase="plan"`) or verify after one (`phase="verify"`) and decide
    continue / retry / replan / done. `completed`: subtasks done so far; `current_task`: the one
    just attempted; `retries_used` / `retry_budget`: how many retries are spent / allowed."""

    answer_type: ClassVar[type[VLMAnswer]] = LongHorizonAnswer
    image_count: ClassVar[int | None] = None
    kind: Literal["long_horizon"] = "long_horizon"
    phase: Literal["plan", "verify"]
    completed: tuple[str, ...] = ()
    current_task: str | None = None
    retries_used: int = Field(default=0, ge=0)
    retry_budget: int = Field(default=4, ge=0)

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        problems = super().answer_problems(answer)
        if problems:
            return problems
        assert isinstance(answer, LongHorizonAnswer)
        if answer.decision in ("continue", "replan") and not answer.tasks:
            problems.append(f"decision {answer.decision!r} needs at least one remaining task")
        if answer.decision == "retry" and self.phase == "plan":
            problems.append("decision 'retry' makes no sense when planning (nothing was attempted)")
        if answer.decision == "retry" and self.retries_used >= self.retry_budget:
            problems.append(f"decision 'retry' but the retry budget ({self.retry_budget}) is spent")
        return problems


# --------------------------------------------------------------------------------------------
# Registry and helpers
# --------------------------------------------------------------------------------------------

AnyQuery = RolesPlanQuery | ReferencePointsQuery | ViewPointsQuery | RayVoteQuery | GraspAffordanceQuery | LongHorizonQuery

#: kind -> query class
QUERY_TYPES: dict[str, type[VLMQuery]] = {
    cls.model_fields["kind"].default: cls
    for cls in (RolesPlanQuery, ReferencePointsQuery, ViewPointsQuery, RayVoteQuery, GraspAffordanceQuery, LongHorizonQuery)
}


def point_targets_from_plan(plan: RolesPlanAnswer) -> tuple[PointTarget, ...]:
    """The points to localize for a plan: one per GRASP / APPLY_ACTION / WAYPOINT step (named
    `step{i}_{label}`), plus, in tool mode, the functional tip for the first GRASP step
    (`step{i}_functional_tip`, described by the first FUNCTIONAL_TIP moving reference)."""
    targets: list[PointTarget] = []
    tip_desc = next((s.moving_ref_description for s in plan.plan if s.moving_ref_kind == "FUNCTIONAL_TIP"), None)
    tip_added = False
    for i, step in enumerate(plan.plan):
        if step.label not in POINT_STEP_LABELS:
            continue
        targets.append(
            PointTarget(name=f"step{i}_{step.label.lower()}", step_index=i, label=step.label, description=step.geometric_meaning)
        )
        if step.label == "GRASP" and plan.need_tool and tip_desc and not tip_added:
            targets.append(PointTarget(name=f"step{i}_functional_tip", step_index=i, label="FUNCTIONAL_TIP", description=tip_desc))
            tip_added = True
    return tuple(targets)
