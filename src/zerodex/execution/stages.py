"""The stages of one subtask and the typed failure a stage ends an episode with.

A failure is a value the closed loop acts on (retry, replan), not an exception: `StageFailure`
names the stage and a stable code (`grounding`, `no_trajectory`, `no_grasp`,
`motion_infeasible:<reason>`, `execution:<reason>`), the task benchmark's failure breakdown.
Grasps are validated in physics inside the motion stage (only the arm-feasible ones); when none
passes, that stage fails with reason and code `no_grasp`.
"""

from __future__ import annotations

from dataclasses import dataclass

from zerodex.execution.errors import ExecutionError

#: In execution order; each stage's value is saved to the run directory once it completes.
STAGES = ("capture", "grounding", "trajectory", "grasps", "motion", "execution", "observation")

#: Failure codes by stage (the motion and execution codes get the reason appended after a colon).
FAILURE_CODES = {
    "capture": "capture",
    "grounding": "grounding",
    "trajectory": "no_trajectory",
    "grasps": "no_grasp",
    "motion": "motion_infeasible",
    "execution": "execution",
    "observation": "observation",
}


@dataclass(frozen=True)
class StageFailure:
    """Why an episode stopped at `stage`: `reason` a short stable word (a motion reason such as
    `collision`, an execution reason such as `grasp_lost`), `detail` one line for people."""

    stage: str
    reason: str
    detail: str = ""

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ExecutionError(f"stage failure: stage must be one of {STAGES}, got {self.stage!r}")
        if not self.reason:
            raise ExecutionError(f"stage failure at {self.stage}: the reason must not be empty")

    @property
    def code(self) -> str:
        """The failure's key in the task benchmark's breakdown."""
        if self.reason == "no_grasp":  # also from the motion stage: arm-feasible grasps, none validated
            return "no_grasp"
        base = FAILURE_CODES[self.stage]
        if self.stage in ("motion", "execution"):
            return f"{base}:{self.reason}"
        return base

    def to_json(self) -> dict[str, str]:
        return {"stage": self.stage, "reason": self.reason, "code": self.code, "detail": self.detail}
