"""Plans from a scenario's roles, and the way back: which true surface a step's words refer to.

The simulated VLM writes every description it gives as plain words followed by an exact tag,
`(object 'mug_0', part 'grasp')`, so that later queries carrying those descriptions (point
targets, ray votes, grasp affordance) can be answered for the surface the plan meant, right or
wrong. Descriptions without a tag are matched by object and part names, then by step label.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from zerodex.sim.sim_vlm.errors import SimVLMError
from zerodex.sim.sim_vlm.truth import SimTruth, SurfaceTruth, TaskTruth

_TAG = re.compile(r"object '([^']+)'(?:\s*,\s*part '([^']+)')?")


@dataclass(frozen=True)
class StepSpec:
    """One step of a plan in ground-truth terms: primitive, what moves, and where its point is.

    label: GRASP / APPLY_ACTION / WAYPOINT / RELEASE / HOLD; moving_ref_kind: FUNCTIONAL_TIP or
    TARGET_BODY_REF; moving_object/moving_part: the moving reference; object_name/part_name: the
    surface the step's 2D point lies on (part None: the object as a whole).
    """

    label: str
    moving_ref_kind: str
    moving_object: str
    moving_part: str | None
    object_name: str
    part_name: str | None


def describe_surface(object_name: str, part_name: str | None) -> str:
    """Words for a surface plus the exact tag the simulated VLM reads back."""
    if part_name is None:
        return f"{object_name} as a whole (object '{object_name}')"
    return f"the {part_name.replace('_', ' ')} of {object_name} (object '{object_name}', part '{part_name}')"


def plan_steps(task: TaskTruth, *, mode: str | None = None) -> tuple[StepSpec, ...]:
    """The true plan of `task` (or of the task read in another `mode`, for injected mode errors).

    Tool mode: GRASP the tool's grasp part, APPLY_ACTION its functional tip to the target, a
    WAYPOINT of the tip at the destination's part when the skill carries the target there
    (`TaskTruth.ends_at_destination`: where a sweep's stroke ends), then the task's final step
    (RELEASE or HOLD). Pick mode: GRASP the target's grasp part, WAYPOINT to
    the destination's placement part (or the target's own place when there is no destination),
    then the final step. The final step's point is the last point step's surface.
    """
    mode = mode or task.mode
    if mode == "tool":
        tool = task.tool if task.tool is not None else task.target
        tip = ("FUNCTIONAL_TIP", tool, task.tip_part)
        steps = [
            StepSpec("GRASP", *tip, tool, task.grasp_part),
            StepSpec("APPLY_ACTION", *tip, task.target, task.apply_part),
        ]
        if task.ends_at_destination and task.destination is not None:
            steps.append(StepSpec("WAYPOINT", *tip, task.destination, task.place_part))
    else:
        body = ("TARGET_BODY_REF", task.target, None)
        if task.destination is not None:
            where = (task.destination, task.place_part)
        else:
            where = (task.target, task.apply_part)
        steps = [StepSpec("GRASP", *body, task.target, task.grasp_part), StepSpec("WAYPOINT", *body, *where)]
    last = steps[-1]
    steps.append(StepSpec(task.final_step, last.moving_ref_kind, last.moving_object, last.moving_part, last.object_name, last.part_name))
    return tuple(steps)


def step_geometric_meaning(step: StepSpec) -> str:
    if step.label == "WAYPOINT" and step.moving_ref_kind == "FUNCTIONAL_TIP":
        return f"where the tool's working end finishes: on {describe_surface(step.object_name, step.part_name)}"
    verb = {
        "GRASP": "grasp point on",
        "APPLY_ACTION": "where the tool acts: on",
        "WAYPOINT": "where the object is placed: on",
        "RELEASE": "release above",
        "HOLD": "hold at",
    }[step.label]
    return f"{verb} {describe_surface(step.object_name, step.part_name)}"


def step_moving_description(step: StepSpec) -> str:
    if step.moving_ref_kind == "TARGET_BODY_REF":
        return f"reference point at the centre of {describe_surface(step.moving_object, None)}"
    return f"functional tip: {describe_surface(step.moving_object, step.moving_part)}"


def resolve_surface(truth: SimTruth, text: str, label: str | None = None, step_index: int | None = None) -> SurfaceTruth:
    """The true surface a description refers to.

    In order: the exact tag `(object 'o', part 'p')`; else the longest known object name that
    occurs in the text as a word, with the longest of its part names that occurs too; else, from
    the task's true plan, the surface of the step with this `label` (at `step_index` when that
    step has the label) or, for FUNCTIONAL_TIP, the tool's tip. Raises `SimVLMError` otherwise.
    """
    m = _TAG.search(text)
    if m is not None and m.group(1) in truth.objects:
        obj = truth.object(m.group(1))
        part = m.group(2)
        if part is None or part in obj.parts:
            return obj.surface(part)
    lowered = text.lower()
    for name in sorted(truth.objects, key=len, reverse=True):
        if _has_word(lowered, name.lower()):
            obj = truth.object(name)
            for part in sorted(obj.parts, key=len, reverse=True):
                if _has_word(lowered, part.lower()) or _has_word(lowered, part.replace("_", " ").lower()):
                    return obj.surface(part)
            return obj.whole
    task = truth.task
    if task is not None and label is not None:
        if label == "FUNCTIONAL_TIP" and task.tool is not None:
            return truth.object(task.tool).surface(task.tip_part)
        if label == "TARGET_BODY_REF":
            return truth.object(task.target).whole
        steps = plan_steps(task)
        if step_index is not None and 0 <= step_index < len(steps) and steps[step_index].label == label:
            chosen = steps[step_index]
        else:
            chosen = next((s for s in steps if s.label == label), None)
        if chosen is not None:
            return truth.object(chosen.object_name).surface(chosen.part_name)
    raise SimVLMError(f"{truth.source}: cannot tell which object part {text!r} (label {label}) refers to")


def _has_word(text: str, word: str) -> bool:
    return re.search(r"(?<![A-Za-z0-9_])" + re.escape(word) + r"(?![A-Za-z0-9_])", text) is not None
