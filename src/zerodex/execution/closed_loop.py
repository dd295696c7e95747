"""The closed loop of long tasks: plan a queue of subtasks, run each, observe, verify, decide.

    (L0, d0) = Phi(I0, l)                               TaskPlanQuery on the first capture
    for each attempt:   run the step runner on L[0]     (the single-step pipeline by default)
                        between_steps(k)                (a simulated person may act here)
                        I' = env.capture()              (the current images are the truth)
                        (alpha, d', L') = Phi(I', l, L, d)   TaskVerifyQuery with goal, original
                                                        plan, history, claimed state, robot report
                        evidence (verification.py) may overrule a verifier "succeeded"
        continue -> L = L[1:]; retry -> L[0] again, grounded afresh from new images;
        replan -> L = L'; done -> stop
        defer (the loop's, not the verifier's): a retry of a subtask whose attempt never moved the
        robot (no grasp, no motion) waits while the first queued subtask not yet failed goes first

Retries are counted over the whole task: every attempt at a subtask whose previous attempt was
judged failed counts one, whatever decision led to it (a retry, or a replan that puts the failed
subtask back); re-doing a subtask that had succeeded and was undone by a scene change is not a
retry. When the next attempt would spend more than `retry_budget` retries the loop stops with
`retry_budget_exhausted`. The step cap is `step_cap_factor` x the initial plan's length attempts
(`step_cap`). Attempt k runs the pipeline with seed `pipeline.seed + k - 1`. Every decision, its reason, the evidence and the images it saw are written to
`<run_dir>/decisions.jsonl` (one JSON line each), the captures to `<run_dir>/observations/NN/`,
each attempt's stages to `<run_dir>/attempts/NN/`, and the whole report to `<run_dir>/long_horizon.json`.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from zerodex.atomic import write_json_atomic
from zerodex.capture import Capture, save_capture
from zerodex.env import Env
from zerodex.execution.errors import ExecutionError
from zerodex.execution.pipeline import PipelineSettings, run_single_step
from zerodex.execution.verification import MOVED_MIN_M, OFF_TARGET_M, AttemptEvidence, assess_attempt, combine
from zerodex.vlm.long_horizon import (
    AttemptRecord,
    ClaimedObject,
    Subtask,
    TaskPlanQuery,
    TaskVerifyAnswer,
    TaskVerifyQuery,
)
from zerodex.vlm.queries import QueryImage

log = logging.getLogger("zerodex.execution.closed_loop")

#: How a long task ended.
OUTCOMES = ("done", "retry_budget_exhausted", "step_cap", "plan_failed", "vlm_error")
#: A step runner: (env, backend, run_dir, instruction, settings) -> EpisodeReport, as run_single_step.
StepRunner = Callable[..., Any]


@dataclass(frozen=True)
class LoopSettings:
    """retry_budget: retries over the whole task (the paper's four); step_cap_factor: attempts
    allowed per subtask of the initial plan; pipeline: the single-step settings; moved_min_m /
    off_target_m: the evidence thresholds (verification.py); defer_unmoved: when the verifier asks
    to retry a subtask whose attempt failed before the robot moved (the evidence's only reasons are
    `no_execution:`: no grasp found, no motion planned), the first queued subtask whose last attempt
    did not fail (or that was not tried yet) goes first, the rest keeping their order (decision
    "defer"): what blocked the first (an item beside the one to grasp, in the hand's way) may be
    gone after it. The deferred subtask's next attempt still counts a retry; with no such subtask
    queued it is retried at once."""

    retry_budget: int = 4
    step_cap_factor: int = 3
    defer_unmoved: bool = True
    pipeline: PipelineSettings = PipelineSettings()
    moved_min_m: float = MOVED_MIN_M
    off_target_m: float = OFF_TARGET_M

    def __post_init__(self) -> None:
        if self.retry_budget < 0 or self.step_cap_factor < 1:
            raise ExecutionError("closed loop: retry_budget must be >= 0 and step_cap_factor >= 1")


@dataclass(frozen=True)
class LoopDecision:
    """One verification: the attempt it judged, the verifier's answer, the evidence, what the loop did."""

    attempt: int
    subtask: Subtask
    step_failure: str | None
    verifier_outcome: str
    verifier_decision: str
    verifier_reason: str
    evidence: AttemptEvidence
    outcome: str
    overruled: bool
    decision: str
    reason: str
    queue_after: tuple[Subtask, ...]
    retries_used: int
    images: tuple[str, ...]
    scene: str

    def to_json(self) -> dict[str, Any]:
        return {"attempt": self.attempt, "subtask": self.subtask.model_dump(), "step_failure": self.step_failure,
                "verifier": {"outcome": self.verifier_outcome, "decision": self.verifier_decision, "reason": self.verifier_reason},
                "evidence": self.evidence.to_json(), "outcome": self.outcome, "overruled": self.overruled,
                "decision": self.decision, "reason": self.reason, "queue_after": [t.model_dump() for t in self.queue_after],
                "retries_used": self.retries_used, "images": list(self.images), "scene": self.scene}


@dataclass(frozen=True, eq=False)
class LongHorizonReport:
    """A whole long task: the plan, every decision, how it ended, what it cost."""

    instruction: str
    plan: tuple[Subtask, ...]
    scene: str
    decisions: tuple[LoopDecision, ...]
    outcome: str
    detail: str
    retries_used: int
    replans: int
    attempts: int
    wall_s: float
    step_reports: tuple[Any, ...] = field(default=(), repr=False)

    @property
    def done(self) -> bool:
        return self.outcome == "done"

    def to_json(self) -> dict[str, Any]:
        return {"format": "zerodex-long-horizon", "version": 1, "instruction": self.instruction,
                "plan": [t.model_dump() for t in self.plan], "scene": self.scene, "outcome": self.outcome,
                "detail": self.detail, "retries_used": self.retries_used, "replans": self.replans,
                "attempts": self.attempts, "wall_s": self.wall_s, "decisions": [d.to_json() for d in self.decisions]}


#: Called as on_event(kind, data) with kind "plan", "attempt", "decision" or "end" (for live displays).
EventSink = Callable[[str, dict[str, Any]], None]


def run_long_horizon(
    env: Env,
    backend: Any,
    instruction: str,
    run_dir: str | Path,
    settings: LoopSettings = LoopSettings(),
    step_runner: StepRunner = run_single_step,
    between_steps: Callable[[int], Any] | None = None,
    on_event: EventSink | None = None,
    action_store: Any = None,
) -> LongHorizonReport:
    """Run the long task `instruction` on `env` (see the module docstring)."""
    root = Path(run_dir)
    root.mkdir(parents=True, exist_ok=True)
    (root / "decisions.jsonl").write_text("")
    say = on_event or (lambda kind, data: None)
    t0 = time.perf_counter()

    cap, images = _observe(env, root, 0)
    try:
        plan = _ask(backend, TaskPlanQuery(instruction=instruction, images=_images(cap)))
    except Exception as exc:  # a VLM that errs on every retry and re-ask
        detail = f"the plan could not be made: {type(exc).__name__}: {exc}"
        report = LongHorizonReport(instruction, (), "", (), "plan_failed", detail, 0, 0, 0, time.perf_counter() - t0)
        _finish(root, report, say)
        return report
    original = tuple(plan.tasks)
    scene = plan.scene
    say("plan", {"scene": scene, "tasks": [t.instruction for t in original], "images": images})
    log.info("plan: %s", "; ".join(t.instruction for t in original))
    queue = list(original)
    cap_steps = settings.step_cap_factor * len(original)
    claimed: dict[str, str] = {(t.object or t.instruction): "not handled yet" for t in original}
    history: list[AttemptRecord] = []
    decisions: list[LoopDecision] = []
    reports: list[Any] = []
    last_outcome: dict[str, str] = {}
    ran_clean: set[str] = set()  # subtasks an attempt of which executed with no robot-side failure
    retries = replans = attempts = 0
    outcome, detail = "step_cap", f"the step cap of {cap_steps} attempts was reached"

    while attempts < cap_steps:
        sub = queue[0]
        key = sub.instruction.strip().lower()
        if last_outcome.get(key) == "failed":
            if retries >= settings.retry_budget:
                outcome, detail = "retry_budget_exhausted", f"{sub.instruction!r} failed and all {settings.retry_budget} retries are spent"
                break
            retries += 1
        attempts += 1
        say("attempt", {"attempt": attempts, "instruction": sub.instruction, "retries_used": retries})
        known_before = tuple(env.known_objects())
        # each attempt seeds the grasp sampler and planner afresh: a retry is a new try, not a replay
        pipeline = dataclasses.replace(settings.pipeline, seed=settings.pipeline.seed + attempts - 1)
        step = step_runner(env, backend, root / "attempts" / f"{attempts:02d}", sub.instruction, pipeline,
                           action_store=action_store)
        reports.append(step)
        if between_steps is not None:
            between_steps(attempts)
        cap, images = _observe(env, root, attempts)
        evidence = assess_attempt(step, known_before, env.known_objects(), settings.moved_min_m, settings.off_target_m)
        query = TaskVerifyQuery(
            instruction=instruction, images=_images(cap), original_plan=original, current_task=sub,
            queue=tuple(queue[1:]), history=tuple(history),
            claimed=tuple(ClaimedObject(name=k, claim=v) for k, v in claimed.items()),
            robot_report=(f"stopped at {step.failure.code}: {step.failure.detail}; " if step.failure else "ran to the end; ")
            + evidence.summary(),
            scene_before=scene, retries_used=retries, retry_budget=settings.retry_budget)
        try:
            answer = _ask(backend, query)
        except Exception as exc:
            outcome, detail = "vlm_error", f"verification failed: {type(exc).__name__}: {exc}"
            break
        judged = combine(answer.last_outcome, evidence, key in ran_clean)
        if not evidence.failed:
            ran_clean.add(key)
        decision, new_queue, reason = _decide(answer, judged.outcome, judged.overruled, sub, queue)
        fresh = next((j for j, t in enumerate(new_queue) if j > 0 and t.instruction.strip().lower() != key
                      and last_outcome.get(t.instruction.strip().lower()) != "failed"), None)
        if settings.defer_unmoved and decision == "retry" and evidence.did_not_act and fresh is not None:
            decision, new_queue = "defer", [new_queue[fresh], *new_queue[:fresh], *new_queue[fresh + 1:]]
            reason = f"{reason}; the robot did not move, so {new_queue[0].instruction!r} goes first"
        if decision == "replan":
            replans += 1
        last_outcome[key] = judged.outcome
        name = sub.object or sub.instruction
        claimed[name] = (f"placed at {sub.destination}" if sub.destination else "done") if judged.outcome == "succeeded" \
            else "not achieved (last attempt failed)"
        history.append(AttemptRecord(instruction=sub.instruction, outcome=f"{judged.outcome}: {judged.why}", decision=decision))
        scene = answer.scene
        d = LoopDecision(attempts, sub, None if step.failure is None else step.failure.code, answer.last_outcome,
                         answer.decision, answer.reason, evidence, judged.outcome, judged.overruled, decision,
                         reason, tuple(new_queue), retries, images, answer.scene)
        decisions.append(d)
        with (root / "decisions.jsonl").open("a") as f:
            f.write(json.dumps(d.to_json()) + "\n")
        say("decision", d.to_json())
        log.info("attempt %d %r: %s -> %s (%s)", attempts, sub.instruction, judged.outcome, decision, reason)
        if decision == "done":
            outcome, detail = "done", answer.reason or "the verifier saw the goal reached"
            break
        queue = new_queue
        if not queue:
            outcome, detail = "done", "the queue is empty"
            break
    report = LongHorizonReport(instruction, original, plan.scene, tuple(decisions), outcome, detail, retries, replans,
                               attempts, time.perf_counter() - t0, tuple(reports))
    _finish(root, report, say)
    return report


def _decide(answer: TaskVerifyAnswer, outcome: str, overruled: bool, sub: Subtask,
            queue: list[Subtask]) -> tuple[str, list[Subtask], str]:
    """(decision, the queue from now on, why) from the verifier's answer and the judged outcome."""
    tasks = list(answer.tasks)
    if overruled:
        # the verifier believed the attempt succeeded: its queue lacks the subtask; put it first
        rest = [t for t in tasks if t.instruction.strip().lower() != sub.instruction.strip().lower()]
        if answer.decision == "replan":
            return "replan", [sub, *rest], f"replan with the failed subtask first ({answer.reason})"
        return "retry", [sub, *queue[1:]], "the robot-side evidence shows the attempt failed"
    if answer.decision == "continue":
        return "continue", queue[1:] or tasks, answer.reason or "the attempt succeeded"
    if answer.decision == "retry":
        return "retry", [sub, *queue[1:]], answer.reason or "the attempt failed"
    if answer.decision == "replan":
        return "replan", tasks, answer.reason or "the scene changed"
    if outcome == "failed":  # "done" although the attempt failed: the goal is reached anyway
        return "done", [], answer.reason or "the goal is reached"
    return "done", [], answer.reason or "the goal is reached"


def _observe(env: Env, root: Path, index: int) -> tuple[Capture, tuple[str, ...]]:
    cap = env.capture()
    folder = root / "observations" / f"{index:02d}"
    save_capture(cap, folder, remove_stale=False)
    return cap, tuple(sorted(str(p.relative_to(root)) for p in folder.rglob("*.png")))


def _images(cap: Capture) -> tuple[QueryImage, ...]:
    return tuple(QueryImage(name, cap.images[name]) for name in cap.rig.names)


def _ask(backend: Any, query: Any) -> Any:
    async def go() -> Any:
        try:
            return await backend.ask(query)
        finally:
            await backend.aclose()

    return asyncio.run(go())


def _finish(root: Path, report: LongHorizonReport, say: EventSink) -> None:
    write_json_atomic(root / "long_horizon.json", report.to_json())
    say("end", {"outcome": report.outcome, "detail": report.detail, "retries_used": report.retries_used,
                "replans": report.replans, "attempts": report.attempts, "wall_s": report.wall_s})
    log.info("long task %s: %s", report.outcome, report.detail)
