"""After an execution that stopped part-way, back the robot out to its home configuration.

`recover(env, near)` re-estimates the scene (`env.known_objects()`, settled on the supports as the
pipeline does), plans a release, a straight lift and a transit home from the robot's state
(`motion.plan_recovery`, the hand allowed to touch `near`, the object the stopped plan was at) and
executes it. Without it every later plan starts where the failure left the arm, often with the
fingertips on the table, and a transit from a configuration in contact is refused (throw_away_trash
tuning seeds 103 and 113: every edge pinch after a lost drag). `recover_after(env, report, near)`
does it only when the report says the execution stopped for one of `RECOVERABLE_FAILURES`.
Everything here is what a real robot knows: its state, the estimates, what `execute` reports.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from zerodex.errors import ZeroDexError


#: The execution failures after which the robot backs out by itself. Never after `stopped` (a user
#: or a safety check stopped it on purpose) or `driver_error` (it cannot be commanded): a person
#: decides what comes next.
RECOVERABLE_FAILURES = frozenset({"grasp_lost", "collision", "tracking_error", "timeout"})


@dataclass(frozen=True)
class Recovery:
    """done: the robot is back home; detail: "home", or why not (the planner's refusal, or the
    execution's failure: it stays where that left it); wall_s: planning and execution (s)."""

    done: bool
    detail: str
    wall_s: float

    def to_json(self) -> dict[str, Any]:
        return {"done": self.done, "detail": self.detail, "wall_s": self.wall_s}


def recover_after(env: Any, report: Any, near: str | None = None, seed: int = 0) -> Recovery | None:
    """`recover` after the `ExecutionReport` `report` when it stopped part-way for one of the
    `RECOVERABLE_FAILURES`; None (nothing moves) when it completed or was stopped on purpose."""
    if report.completed or report.reason not in RECOVERABLE_FAILURES:
        return None
    return recover(env, near, seed)


def recover(env: Any, near: str | None = None, seed: int = 0) -> Recovery:
    """Open the hand, lift it and go home from where the robot stands; `near`: the known object the
    hand may be touching (ignored when it is not a movable known object now)."""
    from zerodex.execution.support import settle_on_supports
    from zerodex.motion import Infeasible, build_planning_model
    from zerodex.motion.recovery import plan_recovery

    t0 = time.perf_counter()
    try:
        known, _ = settle_on_supports(env.known_objects())
        if not any(k.name == near and not k.fixed for k in known):
            near = None
        model = build_planning_model(list(known), env.T_world_base(), supports=("table",))
        state = env.robot_state()
        plan = plan_recovery(model, state.q_arm_rad, state.hand_rad, near=near, seed=seed)
        if isinstance(plan, Infeasible):
            return Recovery(False, f"refused: {plan.reason} ({plan.segment})", time.perf_counter() - t0)
        report = env.execute(plan.robot_trajectory())
    except ZeroDexError as exc:  # an estimate or a model it cannot use: the robot stays, the caller goes on
        return Recovery(False, f"error: {type(exc).__name__}: {exc}", time.perf_counter() - t0)
    if not report.completed:
        return Recovery(False, f"stopped: {report.reason}: {report.detail}", time.perf_counter() - t0)
    return Recovery(True, "home", time.perf_counter() - t0)
