"""Typed queries of the closed loop of long tasks: the initial plan and the verification after each attempt.

    kind          query class        answer class        images
    "task_plan"   TaskPlanQuery      TaskPlanAnswer      every view     (L0, d0) = Phi(I0, l)
    "task_verify" TaskVerifyQuery    TaskVerifyAnswer    every view     (alpha, d', L') = Phi(I', l, L, d)

The verification query carries the overall goal, the original plan (each subtask with the object
it moves and the destination chosen for it, which stay unless the images require a change), the
history of attempts with their outcomes, the claimed state (what the system believes about each
object and what the hand holds) and what the robot itself sensed during the last attempt. The
answers are tolerant where models drift (a subtask given as a bare string, capitalised decisions
and outcomes, "null" as a string) and strict where the loop depends on them (`answer_problems`).
Both queries render their own prompt fields (`prompt_fields`), read by `zerodex.vlm.prompts`.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from zerodex.vlm.queries import Decision, VLMAnswer, VLMQuery

#: How the last attempt turned out, as the verifier judges it from the images.
Outcome = Literal["succeeded", "failed", "unclear"]
#: An object's state as the verifier reports it.
ObjectState = Literal["done", "pending", "undone", "gone", "new"]
_OUTCOME_WORDS = {"success": "succeeded", "successful": "succeeded", "succeed": "succeeded", "ok": "succeeded",
                  "fail": "failed", "failure": "failed", "unknown": "unclear", "uncertain": "unclear"}
_STATE_WORDS = {"placed": "done", "complete": "done", "completed": "done", "todo": "pending", "not started": "pending",
                "moved": "undone", "displaced": "undone", "removed": "gone", "missing": "gone", "added": "new"}


def _word(value: Any, synonyms: dict[str, str]) -> Any:
    if not isinstance(value, str):
        return value
    w = value.strip().lower().replace("_", " ")
    return synonyms.get(w, w)


def _null(value: Any) -> Any:
    return None if isinstance(value, str) and value.strip().lower() in ("", "null", "none", "nothing") else value


class Subtask(BaseModel):
    """One subtask of the queue: an instruction the single-step pipeline takes, the object it
    moves (or the tool it uses) and where that object goes (None for a tool's action)."""

    model_config = ConfigDict(frozen=True, extra="ignore")
    instruction: str = Field(min_length=1, description="A short instruction one grasp and one motion can achieve.")
    object: str | None = Field(default=None, description="The object the subtask moves or the tool it uses.")
    destination: str | None = Field(default=None, description="Where that object goes, or null.")

    @field_validator("object", "destination", mode="before")
    @classmethod
    def _nullish(cls, value: Any) -> Any:
        return _null(value)


def _subtasks(value: Any) -> Any:
    """A list whose entries may be bare strings (a model's shorthand for the instruction)."""
    if isinstance(value, list):
        return [{"instruction": v} if isinstance(v, str) else v for v in value]
    return value


class TaskPlanAnswer(VLMAnswer):
    """The scene description d0 and the queue L0."""

    scene: str = Field(description="What the cameras show, in one to three sentences.")
    tasks: list[Subtask] = Field(description="The subtasks in the order to do them.")

    @field_validator("tasks", mode="before")
    @classmethod
    def _bare(cls, value: Any) -> Any:
        return _subtasks(value)


class ObjectStatus(BaseModel):
    """One object as the verifier sees it now: `state` done (at its goal), pending (not yet
    handled), undone (was placed, no longer is), gone (no longer in the scene), new (not in the plan)."""

    model_config = ConfigDict(frozen=True, extra="ignore")
    name: str = Field(min_length=1)
    state: ObjectState
    where: str = Field(default="", description="Where the object is now, in a few words.")

    @field_validator("state", mode="before")
    @classmethod
    def _state(cls, value: Any) -> Any:
        return _word(value, _STATE_WORDS)


class TaskVerifyAnswer(VLMAnswer):
    """(alpha, d_next, L_next): the decision, the scene now and the queue from now on."""

    scene: str = Field(description="What the cameras show now.")
    holding: str | None = Field(description="What the hand holds now, or null.")
    last_outcome: Outcome = Field(description="How the subtask just attempted turned out.")
    objects: list[ObjectStatus] = Field(default_factory=list, description="The state of each object the task concerns.")
    tasks: list[Subtask] = Field(description="The subtasks still to do, in order (the retried one first for retry).")
    decision: Decision
    reason: str = Field(default="", description="One sentence: why this decision.")

    @field_validator("holding", mode="before")
    @classmethod
    def _holding(cls, value: Any) -> Any:
        return _null(value)

    @field_validator("last_outcome", mode="before")
    @classmethod
    def _outcome(cls, value: Any) -> Any:
        return _word(value, _OUTCOME_WORDS)

    @field_validator("decision", mode="before")
    @classmethod
    def _decision(cls, value: Any) -> Any:
        return value.strip().lower() if isinstance(value, str) else value

    @field_validator("tasks", mode="before")
    @classmethod
    def _bare(cls, value: Any) -> Any:
        return _subtasks(value)


class AttemptRecord(BaseModel):
    """One past attempt in the verification's history."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    instruction: str
    outcome: str = Field(description="succeeded / failed, as finally judged, and why in a few words")
    decision: str


class ClaimedObject(BaseModel):
    """What the system believes about one object (it may be wrong: the images are the truth)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    name: str
    claim: str


def _plan_text(tasks: tuple[Subtask, ...]) -> str:
    if not tasks:
        return "(empty)"
    lines = []
    for i, t in enumerate(tasks, 1):
        where = f" -> {t.destination}" if t.destination else ""
        what = f" [{t.object}{where}]" if t.object else ""
        lines.append(f"{i}. {t.instruction}{what}")
    return "\n".join(lines)


class TaskPlanQuery(VLMQuery):
    """Describe the scene and split the goal (`instruction`) into a queue of subtasks."""

    answer_type: ClassVar[type[VLMAnswer]] = TaskPlanAnswer
    image_count: ClassVar[int | None] = None
    kind: Literal["task_plan"] = "task_plan"

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        problems = super().answer_problems(answer)
        if problems:
            return problems
        assert isinstance(answer, TaskPlanAnswer)
        if not answer.tasks:
            problems.append("tasks must list at least one subtask (the goal is not reached in the images)")
        names = [t.instruction.strip().lower() for t in answer.tasks]
        if len(set(names)) != len(names):
            problems.append(f"tasks repeat an instruction: {[t.instruction for t in answer.tasks]}")
        return problems

    def prompt_fields(self) -> dict[str, str]:
        return {}


class TaskVerifyQuery(VLMQuery):
    """Judge the attempt at `current_task` from the images and decide what comes next.

    original_plan: the queue planned first; queue: the subtasks after the current one as the loop
    holds them; history: past attempts; claimed: the system's beliefs; claimed_holding: what it
    believes the hand holds; robot_report: what the robot sensed during the attempt (one line);
    retries_used / retry_budget: over the whole task.
    """

    answer_type: ClassVar[type[VLMAnswer]] = TaskVerifyAnswer
    image_count: ClassVar[int | None] = None
    kind: Literal["task_verify"] = "task_verify"
    original_plan: tuple[Subtask, ...]
    current_task: Subtask
    queue: tuple[Subtask, ...] = ()
    history: tuple[AttemptRecord, ...] = ()
    claimed: tuple[ClaimedObject, ...] = ()
    claimed_holding: str | None = None
    robot_report: str = ""
    scene_before: str = ""
    retries_used: int = Field(default=0, ge=0)
    retry_budget: int = Field(default=4, ge=0)

    def answer_problems(self, answer: VLMAnswer) -> list[str]:
        problems = super().answer_problems(answer)
        if problems:
            return problems
        assert isinstance(answer, TaskVerifyAnswer)
        if answer.decision in ("continue", "replan", "retry") and not answer.tasks:
            problems.append(f"decision {answer.decision!r} needs the queue of remaining subtasks in tasks")
        if answer.decision == "done" and answer.tasks:
            problems.append("decision 'done' but tasks still lists subtasks; give an empty list or another decision")
        if answer.decision == "retry" and answer.last_outcome == "succeeded":
            problems.append("decision 'retry' but last_outcome is 'succeeded'")
        if answer.decision == "retry" and self.retries_used >= self.retry_budget:
            problems.append(f"decision 'retry' but the retry budget ({self.retry_budget}) is spent; replan or stop")
        return problems

    def prompt_fields(self) -> dict[str, str]:
        history = "\n".join(f"- {h.instruction}: {h.outcome} (then {h.decision})" for h in self.history) or "none yet"
        claimed = "\n".join(f"- {c.name}: {c.claim}" for c in self.claimed) or "- nothing recorded"
        return {
            "original_plan": _plan_text(self.original_plan),
            "current_task": _plan_text((self.current_task,))[3:],
            "queue": _plan_text(self.queue),
            "history": history,
            "claimed": claimed,
            "claimed_holding": self.claimed_holding or "nothing",
            "robot_report": self.robot_report or "nothing reported",
            "scene_before": self.scene_before or "not described",
            "retries_used": str(self.retries_used),
            "retry_budget": str(self.retry_budget),
        }


#: The query kinds of this module, by kind.
LONG_HORIZON_QUERY_TYPES: dict[str, type[VLMQuery]] = {"task_plan": TaskPlanQuery, "task_verify": TaskVerifyQuery}
