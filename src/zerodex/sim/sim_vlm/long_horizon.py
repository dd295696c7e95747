"""The simulated VLM's answers for the closed loop: the initial plan and the verification after each attempt.

Ground truth for a long scenario (`LongHorizonTruth`) holds, for one observed scene state, the
whole scene as the simulated VLM sees it and each subtask of the scenario (`ScenarioSpec.subtasks`)
with whether its success conditions hold now (`done`), whether its objects are on the table
(`in_play`), and the scene as a single-step task of that subtask (for the grounding queries the
single-step pipeline asks with the subtask's instruction). `LongHorizonSimVLM` answers:

    task_plan    the in-play subtasks not yet done, in the scenario's order; with the profile's
                 `long_horizon.missing_step_probability` one is left out, with
                 `wrong_order_probability` two neighbours are swapped (each drawn once per plan)
    task_verify  the attempted subtask's true outcome, flipped to "succeeded" with
                 `false_success_probability` when it failed and to "failed" with
                 `false_failure_probability` when it succeeded (one draw per verification); then,
                 on that belief: nothing left -> done; the queue still fits -> continue; the attempt
                 failed and the queue fits -> retry while the budget lasts, else replan; the scene
                 no longer fits the queue (a subtask undone, added, removed or missing) -> replan
                 with the pending subtasks in the scenario's order
    anything else  the query of the subtask whose instruction it carries (exact text, else the
                 subtask whose object names occur in it), answered as for a single-step scene

`observe_long_horizon(scene, views, history)` builds the truth from a rendered state.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zerodex.sim.sim_vlm.answering import answer_query
from zerodex.sim.sim_vlm.backend import SimulatedVLM
from zerodex.sim.sim_vlm.errors import SimVLMError
from zerodex.sim.sim_vlm.profile import DEFAULT_PROFILE_NAME, NoiseProfile
from zerodex.sim.sim_vlm.rng import query_rng
from zerodex.sim.sim_vlm.truth import SimTruth
from zerodex.vlm.backend import VLMReply
from zerodex.vlm.errors import VLMQueryError
from zerodex.vlm.long_horizon import (
    ObjectStatus,
    Subtask,
    TaskPlanAnswer,
    TaskPlanQuery,
    TaskVerifyAnswer,
    TaskVerifyQuery,
)
from zerodex.vlm.queries import VLMQuery

#: An object counts as taken away when its centre is this far below the table top (metres).
OFF_TABLE_BELOW_M = 0.10


@dataclass(frozen=True, eq=False)
class SubtaskTruth:
    """One subtask of a long scenario in one observed state."""

    instruction: str
    objects: tuple[str, ...]
    destination: str | None
    done: bool
    in_play: bool
    truth: SimTruth

    def as_subtask(self) -> Subtask:
        return Subtask(instruction=self.instruction, object=", ".join(self.objects) or None, destination=self.destination)


@dataclass(frozen=True, eq=False)
class LongHorizonTruth:
    """The whole scene (`scene`, its task the scenario's overall one), the subtasks in the
    scenario's order, what the hand holds (object name or None) and the overall goal."""

    scene: SimTruth
    subtasks: tuple[SubtaskTruth, ...]
    holding: str | None
    goal: str

    def subtask_for(self, text: str) -> SubtaskTruth | None:
        """The subtask an instruction means: exact text, else the one whose objects all occur in it."""
        key = text.strip().lower()
        for s in self.subtasks:
            if s.instruction.strip().lower() == key:
                return s
        hits = [s for s in self.subtasks if s.objects and all(o.lower() in key for o in s.objects)]
        return max(hits, key=lambda s: sum(len(o) for o in s.objects)) if hits else None


class LongHorizonSimVLM(SimulatedVLM):
    """The simulated VLM over a `LongHorizonTruth` (see the module docstring); `update(truth)`
    after every observation. Its name stays "sim" and its model "sim:<profile>"."""

    def __init__(self, truth: LongHorizonTruth, profile: str | Path | NoiseProfile = DEFAULT_PROFILE_NAME,
                 seed: int = 0, **kwargs: Any) -> None:
        super().__init__(truth.scene, profile=profile, seed=seed, **kwargs)
        self.long_truth = truth

    def update(self, truth: LongHorizonTruth) -> None:
        self.long_truth = truth
        self.truth = truth.scene

    async def respond(self, query: VLMQuery) -> VLMReply:
        lt = self.long_truth
        try:
            if isinstance(query, TaskPlanQuery):
                answer: Any = answer_task_plan(lt, self.profile, self.seed, query)
            elif isinstance(query, TaskVerifyQuery):
                answer = answer_task_verify(lt, self.profile, self.seed, query)
            else:
                sub = lt.subtask_for(query.instruction)
                answer = answer_query(sub.truth if sub is not None else lt.scene, self.profile, self.seed, query)
        except SimVLMError as exc:
            raise VLMQueryError(f"sim {query.kind} query: {exc}") from None
        return VLMReply(answer=answer, raw_text=answer.model_dump_json())


def answer_task_plan(truth: LongHorizonTruth, profile: NoiseProfile, seed: int, query: TaskPlanQuery) -> TaskPlanAnswer:
    """The in-play, not-done subtasks in order, with the profile's plan errors."""
    tasks = [s.as_subtask() for s in truth.subtasks if s.in_play and not s.done]
    rng = _rng(seed, truth, "task_plan", "plan_errors")
    u_missing, u_order = rng.random(2)
    drop, swap = int(rng.integers(0, 1 << 30)), int(rng.integers(0, 1 << 30))
    errors = profile.long_horizon
    if len(tasks) > 1 and u_missing < errors.missing_step_probability:
        tasks.pop(drop % len(tasks))
    if len(tasks) > 1 and u_order < errors.wrong_order_probability:
        i = swap % (len(tasks) - 1)
        tasks[i], tasks[i + 1] = tasks[i + 1], tasks[i]
    if not tasks:  # nothing to do: the model still names the goal as one subtask
        tasks = [Subtask(instruction=truth.goal)]
    return TaskPlanAnswer(scene=_scene_text(truth, query.view_names, profile), tasks=tasks)


def answer_task_verify(truth: LongHorizonTruth, profile: NoiseProfile, seed: int, query: TaskVerifyQuery) -> TaskVerifyAnswer:
    """Outcome, object states, queue and decision from the truth (see the module docstring)."""
    current = truth.subtask_for(query.current_task.instruction)
    true_ok = bool(current is not None and current.done)
    rng = _rng(seed, truth, "task_verify", "outcome", query.current_task.instruction, len(query.history))
    u = float(rng.random())
    errors = profile.long_horizon
    believed_ok = true_ok
    if not true_ok and u < errors.false_success_probability:
        believed_ok = True
    elif true_ok and u < errors.false_failure_probability:
        believed_ok = False

    def believed_done(s: SubtaskTruth) -> bool:
        return believed_ok if s is current else s.done

    pending = [s for s in truth.subtasks if s.in_play and not believed_done(s)]
    planned = {t.instruction.strip().lower() for t in query.original_plan}
    objects = [ObjectStatus(name=", ".join(s.objects) or s.instruction, state=_state(s, believed_done(s), planned),
                            where="at its goal" if believed_done(s) else ("off the table" if not s.in_play else "on the table"))
               for s in truth.subtasks if s.in_play or s.instruction.strip().lower() in planned]
    scene = _scene_text(truth, query.view_names, profile)
    outcome = "succeeded" if believed_ok else "failed"
    queue = [t.instruction.strip().lower() for t in query.queue]
    rest = [s for s in pending if s is not current]
    fits = [s.instruction.strip().lower() for s in rest] == queue

    def answer(decision: str, tasks: list[SubtaskTruth], reason: str) -> TaskVerifyAnswer:
        return TaskVerifyAnswer(scene=scene, holding=truth.holding, last_outcome=outcome, objects=objects,
                                tasks=[s.as_subtask() for s in tasks], decision=decision, reason=reason)

    if not pending:
        return answer("done", [], "every subtask of the goal is achieved in the images")
    if believed_ok:
        if fits:
            return answer("continue", rest, "the attempt succeeded and the queue still fits the scene")
        return answer("replan", pending, "the scene no longer fits the queue: " + _difference(rest, queue))
    if current is not None and current.in_play and fits:
        if query.retries_used < query.retry_budget:
            return answer("retry", [current, *rest], "the attempt did not achieve its subtask; the objects are still reachable")
        return answer("replan", [current, *rest], "the attempt failed and the retry budget is spent")
    return answer("replan", pending, "the scene no longer fits the queue: " + _difference(rest, queue))


def observe_long_horizon(scene: Any, views: dict[str, Any] | None = None, history: Any = None,
                         holding: str | None = None) -> LongHorizonTruth:
    """The `LongHorizonTruth` of a `SimScene`'s current state (rendered `views`, or a new render);
    `history` (a `PoseHistory`, or the pose-history dict of `SimEnv`'s last execution) for the
    subtasks judged on one."""
    from zerodex.sim.ground_truth import PoseHistory, evaluate_success
    from zerodex.sim.scenarios.spec import subtask_spec
    from zerodex.sim.sim_vlm.from_world import truth_from_ground_truth
    from zerodex.sim.world import TABLE_TOP_Z_M

    spec = scene.scenario.spec
    if not spec.subtasks:
        raise SimVLMError(f"scenario '{spec.name}' has no subtasks: it is not a long-horizon scenario")
    if isinstance(history, dict):
        try:
            history = PoseHistory(np.asarray(history["t_s"]), history["objects"])
        except Exception:  # a history that does not fit (no samples): judged without one
            history = None
    views = views if views is not None else scene.render(depth=False, segmentation=True)
    gt = scene.ground_truth(views)
    whole = truth_from_ground_truth(gt, scene.rig, spec, success=None, holding=holding)
    world = scene.world
    instances = scene.instances

    def on_table(name: str) -> bool:
        return bool(world.T_world_obj(name)[2, 3] > TABLE_TOP_Z_M - OFF_TABLE_BELOW_M)

    subs = []
    for i, t in enumerate(spec.subtasks):
        single = subtask_spec(spec, i)
        moved = t.roles.get("tool") or t.roles.get("target")
        names = tuple(instances.get(moved, [moved])) if moved else ()
        in_play = all(on_table(n) for n in names if n in world.objects)
        done = bool(evaluate_success(single, world, history, instances)["success"]) if in_play else False
        truth = truth_from_ground_truth(_subtask_ground_truth(gt, single, instances), scene.rig, single,
                                        success=done, holding=holding)
        subs.append(SubtaskTruth(t.instruction, names, t.roles.get("destination"), done, in_play, truth))
    return LongHorizonTruth(whole, tuple(subs), holding, spec.instructions[0])


# ------------------------------------------------------------------------------------------ private
def _subtask_ground_truth(gt: Any, single: Any, instances: dict[str, list[str]]) -> Any:
    """`gt` with the subtask's roles and evaluation targets in place of the scenario's."""
    import dataclasses

    from zerodex.sim.ground_truth import expand_names

    roles = {role: tuple(instances.get(obj, [obj])) for role, obj in single.roles.items()}
    targets = {}
    for name, t in single.targets.items():
        names = [n for n in expand_names(t.objects, instances) if n in gt.objects]
        centres = [gt.objects[n].part_centers_world[t.part] for n in names if t.part in gt.objects[n].part_centers_world]
        if centres:
            targets[name] = np.mean(centres, axis=0)
    return dataclasses.replace(gt, roles=roles, targets_world=targets, instruction=single.instructions[0])


def _rng(seed: int, truth: LongHorizonTruth, *identity: object) -> np.random.Generator:
    return query_rng(seed, truth.scene.seed_key.digest, *identity)


def _state(s: SubtaskTruth, done: bool, planned: set[str]) -> str:
    if not s.in_play:
        return "gone"
    if done:
        return "done"
    return "pending" if s.instruction.strip().lower() in planned else "new"


def _difference(rest: list[SubtaskTruth], queue: list[str]) -> str:
    want = [s.instruction.strip().lower() for s in rest]
    extra = [s.instruction for s in rest if s.instruction.strip().lower() not in queue]
    stale = [q for q in queue if q not in want]
    parts = []
    if extra:
        parts.append("to do but not queued: " + "; ".join(extra))
    if stale:
        parts.append("queued but no longer needed: " + "; ".join(stale))
    if not parts:
        parts.append("the order changed")
    return ", ".join(parts)


def _scene_text(truth: LongHorizonTruth, views: tuple[str, ...], profile: NoiseProfile) -> str:
    threshold = profile.occlusion.visible_fraction_threshold
    seen = sorted({o.name for o in truth.scene.objects.values() for v in views if o.whole.fraction_in(v) >= threshold})
    done = [s.instruction for s in truth.subtasks if s.done]
    text = "On the table: " + (", ".join(seen) if seen else "none of the task's objects") + "."
    if done:
        text += " Already achieved: " + "; ".join(done) + "."
    return text
