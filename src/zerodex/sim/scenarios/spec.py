"""The schema of a scenario TOML file: objects and their placement ranges, distractors, roles,
evaluation targets and success conditions.

A scenario file names each object once (`count` > 1 makes instances `<name>_0`, `<name>_1`, ...);
everything else refers to objects by those names (a group name stands for all its instances).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from zerodex.sim.errors import SimError

#: Roles the pipeline and metrics know: the object grasped and moved, the tool, where it goes.
ROLES = ("target", "tool", "destination", "support")
#: Success condition kinds read from the state at the end, and those that need a pose history.
STATE_KINDS = ("in_region", "fraction_in_region", "pouring", "moved_down")
HISTORY_KINDS = ("left_and_returned",)
#: Condition kinds that test objects against a region of another object (need region_of, part).
REGION_KINDS = ("in_region", "fraction_in_region", "pouring", "left_and_returned")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HoldSpec(_Strict):
    """A friction-held vertical slide joint instead of a free joint (`zerodex.sim.objects.SlideHold`):
    the object moves along its z axis only when pushed with more than `frictionloss_n` newtons,
    between `travel_down_m` below and `travel_up_m` above where it was placed; `armature_kg` is
    inertia added to the joint (it keeps the solver's creep under a steady load small)."""

    frictionloss_n: float = Field(gt=0.0)
    travel_down_m: float = Field(gt=0.0)
    travel_up_m: float = Field(default=0.0, ge=0.0)
    armature_kg: float = Field(default=0.05, ge=0.0)


class ObjectEntry(_Strict):
    """One object (or `count` instances of one) of the scenario and its randomization.

    category: one category, or a list to draw from uniformly. x_m, y_m: world ranges of the
    object's origin on the table; yaw_deg: range of its rotation about z. params: fixed category
    parameters (others are drawn). rgba: fixed main colour (otherwise the category's palette).
    fixed: weld the object to the world (default: the category's own default).
    inside: the name of an earlier single-instance entry to place this one in or on: its
      `inside_part` region ('opening' or 'support'); x_m and y_m are then offsets from the region's
      centre and yaw_deg a rotation, all in that object's frame, and the object's lowest point goes
      `z_m` above the region's floor (the cavity floor, or the top surface of a support).
    hold: hold the object with a friction-held slide joint (a peg in a board) instead of a free
      joint; whatever it stands in must then be fixed.
    """

    name: str
    category: str | list[str]
    count: int | tuple[int, int] = 1
    x_m: tuple[float, float]
    y_m: tuple[float, float]
    yaw_deg: tuple[float, float] = (-180.0, 180.0)
    params: dict[str, float | str] = Field(default_factory=dict)
    rgba: tuple[float, float, float, float] | None = None
    fixed: bool | None = None
    description: str = ""
    inside: str | None = None
    inside_part: Literal["opening", "support"] = "opening"
    z_m: float = Field(default=0.0, ge=0.0)
    hold: HoldSpec | None = None

    @field_validator("name")
    @classmethod
    def _name_ok(cls, v: str) -> str:
        if not v or "/" in v or v.startswith("distractor"):
            raise ValueError(f"object name {v!r} must be non-empty, without '/', and not start with 'distractor'")
        return v

    @model_validator(mode="after")
    def _ranges_ok(self) -> ObjectEntry:
        for label, (lo, hi) in (("x_m", self.x_m), ("y_m", self.y_m), ("yaw_deg", self.yaw_deg)):
            if hi < lo:
                raise ValueError(f"object '{self.name}': {label} range [{lo}, {hi}] is empty")
        lo, hi = (self.count, self.count) if isinstance(self.count, int) else self.count
        if not 1 <= lo <= hi:
            raise ValueError(f"object '{self.name}': count {self.count} must be >= 1 (and lo <= hi)")
        return self

    @property
    def categories(self) -> list[str]:
        return [self.category] if isinstance(self.category, str) else list(self.category)

    @property
    def count_range(self) -> tuple[int, int]:
        return (self.count, self.count) if isinstance(self.count, int) else tuple(self.count)  # type: ignore[return-value]


class Distractors(_Strict):
    """Extra objects that play no role: how many (inclusive range), drawn from which categories, where."""

    count: tuple[int, int] = (0, 0)
    categories: list[str] = Field(default_factory=list)
    x_m: tuple[float, float] = (-0.15, 0.30)
    y_m: tuple[float, float] = (-0.32, 0.32)


class TargetSpec(_Strict):
    """An evaluation target: the mean of the centres of `part` over `objects` (names or groups)."""

    objects: list[str]
    part: str
    description: str = ""


class Condition(_Strict):
    """One success condition; the scenario succeeds when all hold.

    An object's centre is the centre of its bounding box (object frame), or, for the region
    conditions, the centre of its `point_part` when one is named (`part_center_obj`: a wok's
    'opening', whose long handle puts the bounding box's centre 9 cm off the bowl's). State
    conditions read the state at the end:
    in_region: the centre of every object in `objects` lies in the `part` region ('opening' or
      'support') of object `region_of`.
    fraction_in_region: at least `fraction` of `objects` do.
    pouring: object `objects[0]` is tilted by at least `min_tilt_deg` from upright and its
      `tip_part` lies over the `part` region of `region_of` (horizontally inside it, and from the
      region's bottom up to `max_height_above_m` above its top: a spout dipped into the opening counts).
    moved_down: every object in `objects` lies at least `min_depth_m` lower (its origin, world z)
      than at the start: the first sample of the pose history when there is one, else where the
      scene placed it (a friction-held object does not move while the scene settles).
    History conditions need the poses sampled during the execution (`PoseHistory`):
    left_and_returned: at least `fraction` of `objects` lay in the `part` region of `region_of` at
      the first sample, left it and came back: each one's centre rose at least `min_rise_m` above
      the region's top (the rim), in `region_of`'s frame at the same instant, for at least
      `min_away_s` without a break, and lies in the region at the last sample.
    """

    kind: Literal["in_region", "fraction_in_region", "pouring", "moved_down", "left_and_returned"]
    objects: list[str]
    region_of: str | None = None
    part: str | None = None
    point_part: str | None = None
    fraction: float = Field(default=1.0, gt=0.0, le=1.0)
    tip_part: str = "functional_tip"
    min_tilt_deg: float = 35.0
    max_height_above_m: float = 0.25
    min_depth_m: float = Field(default=0.01, gt=0.0)
    min_rise_m: float = Field(default=0.01, ge=0.0)
    min_away_s: float = Field(default=0.05, ge=0.0)
    description: str = ""

    @model_validator(mode="after")
    def _kind_fields_ok(self) -> Condition:
        if not self.objects:
            raise ValueError(f"condition '{self.kind}': objects must not be empty")
        if self.kind in REGION_KINDS and (not self.region_of or not self.part):
            raise ValueError(f"condition '{self.kind}' needs region_of and part")
        if self.point_part is not None and self.kind not in ("in_region", "fraction_in_region"):
            raise ValueError(f"condition '{self.kind}': point_part is for in_region and fraction_in_region only")
        return self

    @property
    def needs_history(self) -> bool:
        """Whether the condition is judged on a pose history rather than on the final state."""
        return self.kind in HISTORY_KINDS


def skill_ends_at_destination(spec: "ScenarioSpec") -> bool:
    """Whether the tool skill of `spec` carries its target into its destination (the broom's debris
    into the dustpan), so that the skill's stroke ends there: tool mode, a target and a destination
    of their own, and a success condition judged against a region of the destination (`region_of`)."""
    target, destination = spec.roles.get("target"), spec.roles.get("destination")
    owners = {c.region_of for c in spec.success if getattr(c, "region_of", None)}
    return spec.mode == "tool" and target is not None and destination is not None and target != destination \
        and destination in owners


class SubtaskSpec(_Strict):
    """One subtask of a long scenario, as a single-step task of its own: its instruction, mode and
    skill, its roles and evaluation targets (as a scenario's, `grasp` naming the one object it
    moves) and the success conditions that say it is achieved. `ScenarioSpec.subtask_spec(i)`
    turns it into a single-step spec over the same objects."""

    instruction: str = Field(min_length=1)
    mode: Literal["pick", "tool"]
    skill: str | None = None
    roles: dict[str, str]
    targets: dict[str, TargetSpec]
    success: list[Condition] = Field(min_length=1)


class PerturbationSpec(_Strict):
    """The scene changes a long scenario opts into (`zerodex.sim.perturbation`): which kinds,
    how many events per episode, and the reserve objects a person may bring in (they start off
    the table, on the floor out of every camera's view)."""

    kinds: list[Literal["move_placed", "add_object", "remove_object"]] = Field(min_length=1)
    events: int = Field(default=1, ge=0)
    reserve: list[str] = Field(default_factory=list)


class ScenarioSpec(_Strict):
    """A whole scenario file. `description` documents the randomizations and the success condition.

    skill: in tool mode, the skill category of the atomic action the task needs ('pour', 'sweep',
    'hammer', 'wok_toss'); the simulated VLM answers it as the plan's recipe.
    """

    name: str
    description: str
    mode: Literal["pick", "tool"]
    skill: str | None = None
    instructions: list[str]
    steps: list[str] = Field(default_factory=list)
    subtasks: list[SubtaskSpec] = Field(default_factory=list)
    perturbation: PerturbationSpec | None = None
    objects: list[ObjectEntry]
    distractors: Distractors = Field(default_factory=Distractors)
    roles: dict[str, str]
    targets: dict[str, TargetSpec]
    success: list[Condition]

    @model_validator(mode="after")
    def _references_ok(self) -> ScenarioSpec:
        if not self.instructions:
            raise ValueError("instructions must not be empty")
        groups = [o.name for o in self.objects]
        if len(set(groups)) != len(groups):
            raise ValueError(f"object names repeat: {groups}")
        known = set(groups)
        for role, obj in self.roles.items():
            if role not in ROLES:
                raise ValueError(f"role {role!r} is not one of {ROLES}")
            if obj not in known:
                raise ValueError(f"role {role!r} names unknown object {obj!r} (objects: {sorted(known)})")
        for tname, t in self.targets.items():
            for o in t.objects:
                if not _names_object(o, known):
                    raise ValueError(f"target {tname!r} names unknown object {o!r}")
        if self.skill is not None and self.mode != "tool":
            raise ValueError(f"skill {self.skill!r} is given but mode is {self.mode!r}: a skill belongs to a tool task")
        placed: dict[str, ObjectEntry] = {}
        for o in self.objects:
            if o.inside is not None:
                parent = placed.get(o.inside)
                if parent is None:
                    raise ValueError(f"object '{o.name}': inside names {o.inside!r}, which is not an earlier object")
                if parent.count != 1:
                    raise ValueError(f"object '{o.name}': inside names {o.inside!r}, which has several instances")
            if o.hold is not None and o.count != 1:
                raise ValueError(f"object '{o.name}': a held object must be a single instance")
            placed[o.name] = o
        if self.subtasks and [t.instruction for t in self.subtasks] != self.steps:
            raise ValueError("steps must list the subtasks' instructions, in order")
        for i, t in enumerate(self.subtasks):
            for role, obj in t.roles.items():
                if role not in ROLES or not _names_object(obj, known):
                    raise ValueError(f"subtasks[{i}]: role {role!r} -> {obj!r} is not a known role and object")
            for tname, tgt in t.targets.items():
                if not all(_names_object(o, known) for o in tgt.objects):
                    raise ValueError(f"subtasks[{i}]: target {tname!r} names an unknown object")
            for c in t.success:
                if not all(_names_object(o, known) for o in [*c.objects, *([c.region_of] if c.region_of else [])]):
                    raise ValueError(f"subtasks[{i}]: a success condition names an unknown object")
        if self.perturbation is not None:
            for r in self.perturbation.reserve:
                if not _names_object(r, known):
                    raise ValueError(f"perturbation.reserve names unknown object {r!r}")
        if not self.success:
            raise ValueError("success must list at least one condition")
        for i, c in enumerate(self.success):
            for o in [*c.objects, *([c.region_of] if c.region_of else [])]:
                if not _names_object(o, known):
                    raise ValueError(f"success[{i}] names unknown object {o!r}")
        return self


def subtask_spec(spec: ScenarioSpec, index: int) -> ScenarioSpec:
    """Subtask `index` of a long scenario as a single-step spec over the same objects (same name,
    objects and distractors; the subtask's mode, skill, roles, targets and success)."""
    t = spec.subtasks[index]
    return spec.model_copy(update={"mode": t.mode, "skill": t.skill, "roles": dict(t.roles), "targets": dict(t.targets),
                                   "success": list(t.success), "instructions": [t.instruction], "steps": [],
                                   "subtasks": [], "perturbation": None})


def _names_object(name: str, groups: set[str]) -> bool:
    """True when `name` is a group or one instance of a group ('<group>_<index>')."""
    if name in groups:
        return True
    head, _, index = name.rpartition("_")
    return head in groups and index.isdigit()


def load_scenario_file(path: str | Path) -> ScenarioSpec:
    """Parse and validate one scenario TOML file; SimError names the file and the field."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SimError(f"{p}: cannot read scenario: {exc}") from None
    try:
        return ScenarioSpec.model_validate(doc)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "<top level>"
        raise SimError(f"{p}: field '{loc}': {first['msg']}") from None
