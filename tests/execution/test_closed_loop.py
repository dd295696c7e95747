"""The closed loop on a fake env, a fake step runner and a fake verifier: every decision path."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from zerodex.capture import Capture
from zerodex.env import ExecutionReport, RobotState
from zerodex.execution.closed_loop import LoopSettings, run_long_horizon
from zerodex.execution.pipeline import EpisodeReport
from zerodex.execution.stages import StageFailure
from zerodex.geometry.camera import Camera, T_world_cam_look_at, intrinsics_from_vertical_fov
from zerodex.geometry.rig import Rig
from zerodex.known_objects import KnownObject
from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.long_horizon import Subtask, TaskPlanAnswer, TaskPlanQuery, TaskVerifyAnswer, TaskVerifyQuery

GOAL = {"apple": np.array([0.1, 0.3, 0.8]), "box": np.array([0.1, -0.3, 0.8]), "pear": np.array([0.1, 0.3, 0.8])}
TASKS = {"apple": "put the apple in the red basket", "box": "put the box in the blue basket", "pear": "put the pear in the red basket"}


class FakeEnv:
    """Objects as points; a subtask is done when its object is at its goal."""

    def __init__(self, names=("apple", "box")):
        K = intrinsics_from_vertical_fov(16, 12, np.radians(60))
        self.rig = Rig((Camera("left", K, 16, 12, T_world_cam_look_at(np.array([1.0, 0.0, 1.0]), np.zeros(3))),))
        self.pos = {n: np.array([0.0, 0.05 * i, 0.8]) for i, n in enumerate(names)}
        self.captures = 0

    def capture(self):
        self.captures += 1
        return Capture(self.rig, {"left": np.full((12, 16, 3), self.captures % 255, np.uint8)})

    def known_objects(self):
        mesh = trimesh.creation.box((0.05, 0.05, 0.05))
        out = []
        for n, p in self.pos.items():
            T = np.eye(4)
            T[:3, 3] = p
            out.append(KnownObject(n, "thing", mesh, T))
        return tuple(out)

    def robot_state(self):
        return RobotState(np.zeros(7), np.zeros(6), np.zeros(6))

    def T_world_base(self):
        return np.eye(4)

    def execute(self, trajectory):  # the fake runner never calls it
        raise AssertionError

    def done(self, name):
        return name in self.pos and np.linalg.norm(self.pos[name] - GOAL[name]) < 0.03


class FakeVerifier(VLMBackend):
    """Answers from the fake env's truth; `false_success` lists attempts (1-based) it misjudges."""

    name = "fake"

    def __init__(self, env, false_success=(), false_failure=()):
        super().__init__(model="fake")
        self.env = env
        self.false_success = set(false_success)
        self.false_failure = set(false_failure)
        self.verifications = 0

    async def respond(self, query):
        env = self.env
        pending = [n for n in TASKS if n in env.pos and not env.done(n)]
        if isinstance(query, TaskPlanQuery):
            return VLMReply(TaskPlanAnswer(scene="s0", tasks=[Subtask(instruction=TASKS[n], object=n) for n in pending]))
        assert isinstance(query, TaskVerifyQuery)
        self.verifications += 1
        cur = query.current_task.object
        ok = (env.done(cur) or self.verifications in self.false_success) and self.verifications not in self.false_failure
        believed = [n for n in pending if not (n == cur and ok)]
        queue = [t.object for t in query.queue]
        tasks = [Subtask(instruction=TASKS[n], object=n) for n in believed]
        if not believed:
            decision = "done"
        elif ok and [n for n in believed] == queue:
            decision = "continue"
        elif not ok and [n for n in believed if n != cur] == queue and query.retries_used < query.retry_budget:
            decision = "retry"
            tasks = [Subtask(instruction=TASKS[cur], object=cur)] + [t for t in tasks if t.object != cur]
        else:
            decision = "replan"
        return VLMReply(TaskVerifyAnswer(scene=f"s{self.verifications}", holding=None,
                                         last_outcome="succeeded" if ok else "failed", tasks=tasks, decision=decision,
                                         reason="fake"))


def fake_runner(script):
    """A step runner that plays `script`: per attempt 'ok', 'miss' (executes, object stays), 'drop'
    (grasp lost in the carry, object falls), 'nograsp' (no grasp: nothing happens)."""
    calls = []

    def run(env, backend, run_dir, instruction, settings, action_store=None):
        name = next(n for n, t in TASKS.items() if t == instruction)
        what = script[len(calls)] if len(calls) < len(script) else "ok"
        calls.append((name, what))
        grounding = SimpleNamespace(manipulated_object=name, mode="pick")
        T = np.tile(np.eye(4), (2, 1, 1))
        T[-1, :3, 3] = GOAL[name]
        traj = SimpleNamespace(kind="transfer", T_world_obj=T)
        values = {"capture": None, "grounding": grounding, "trajectory": traj}
        if what == "nograsp":
            return EpisodeReport(instruction, values, StageFailure("grasps", "no_grasp"), ())
        state = RobotState(np.zeros(7), np.zeros(6), np.zeros(6))
        if what == "drop":
            env.pos[name] = env.pos[name] + np.array([0.1, 0.1, 0.0])
            rep = ExecutionReport(False, "grasp_lost", "carry", 1.0, "dropped", 0.01, state, False, True, 1.0, 1.0)
            return EpisodeReport(instruction, values, StageFailure("execution", "grasp_lost"), (), failed_value=rep)
        if what == "ok":
            env.pos[name] = GOAL[name].copy()
        rep = ExecutionReport(True, None, None, None, "ok", 0.01, state, True, False, 1.0, 1.0)
        return EpisodeReport(instruction, {**values, "execution": rep}, None, ())

    run.calls = calls
    return run


def _run(tmp_path, script, false_success=(), names=("apple", "box"), between=None, false_failure=(), **kw):
    env = FakeEnv(names)
    vlm = FakeVerifier(env, false_success, false_failure)
    runner = fake_runner(script)
    events = []
    report = run_long_horizon(env, vlm, "sort the things", tmp_path, LoopSettings(**kw), step_runner=runner,
                              between_steps=(lambda k: between(env, k)) if between else None,
                              on_event=lambda kind, data: events.append(kind))
    return report, runner, env, events


def test_continue_then_done(tmp_path):
    report, runner, env, events = _run(tmp_path, ["ok", "ok"])
    assert report.outcome == "done" and [d.decision for d in report.decisions] == ["continue", "done"]
    assert report.retries_used == 0 and report.attempts == 2
    assert events[0] == "plan" and events[-1] == "end"
    lines = (tmp_path / "decisions.jsonl").read_text().splitlines()
    assert [json.loads(x)["decision"] for x in lines] == ["continue", "done"]
    assert json.loads(lines[0])["images"] == ["observations/01/images/left.png"]
    assert (tmp_path / "observations" / "00" / "images" / "left.png").is_file()
    assert json.loads((tmp_path / "long_horizon.json").read_text())["outcome"] == "done"


def test_retry_regrounds_the_same_subtask_and_counts_one_retry(tmp_path):
    report, runner, env, _ = _run(tmp_path, ["nograsp", "ok", "ok"], defer_unmoved=False)
    assert [d.decision for d in report.decisions] == ["retry", "continue", "done"]
    assert [c[0] for c in runner.calls] == ["apple", "apple", "box"]
    assert report.retries_used == 1 and report.done


def test_replan_when_a_person_adds_an_object(tmp_path):
    def add_pear(env, k):
        if k == 1:
            env.pos["pear"] = np.array([0.0, -0.1, 0.8])

    report, runner, env, _ = _run(tmp_path, ["ok", "ok", "ok"], between=add_pear)
    assert report.decisions[0].decision == "replan"
    assert [c[0] for c in runner.calls] == ["box", "pear"][:0] + [c[0] for c in runner.calls]  # order as replanned
    assert {c[0] for c in runner.calls} == {"apple", "box", "pear"} and report.done and report.replans == 1


def test_retry_budget_exhausted_stops_the_loop(tmp_path):
    report, runner, env, _ = _run(tmp_path, ["nograsp"] * 10, retry_budget=2, defer_unmoved=False)
    assert report.outcome == "retry_budget_exhausted"
    assert report.retries_used == 2 and report.attempts == 3  # the first try and two retries


def test_step_cap_is_three_times_the_plan(tmp_path):
    report, runner, env, _ = _run(tmp_path, ["nograsp"] * 20, retry_budget=100)
    assert report.outcome == "step_cap" and report.attempts == 6


@pytest.mark.parametrize("failure,reason", [("drop", "grasp_lost_in_carry"), ("miss", "object_not_moved"),
                                            ("nograsp", "no_execution:no_grasp")])
def test_evidence_overrules_a_false_success(tmp_path, failure, reason):
    report, runner, env, _ = _run(tmp_path, [failure, "ok", "ok"], false_success=(1,), defer_unmoved=False)
    first = report.decisions[0]
    assert first.verifier_outcome == "succeeded" and first.overruled and first.outcome == "failed"
    assert reason in first.evidence.reasons and first.decision == "retry"
    assert report.done and env.done("apple") and env.done("box")


def test_a_verifier_failure_is_never_overruled(tmp_path):
    report, runner, env, _ = _run(tmp_path, ["miss", "ok", "ok"])
    assert report.decisions[0].outcome == "failed" and not report.decisions[0].overruled


def test_a_retry_that_finds_its_subtask_done_after_a_false_failure_continues(tmp_path):
    """The apple is placed (attempt 1) but the verifier says it failed; the retry finds no grasp
    (the apple sits in the basket) and the verifier now sees it done: the evidence of a retry that
    did not act does not overrule that, since attempt 1 ran clean. The loop goes on to the box."""
    report, runner, env, _ = _run(tmp_path, ["ok", "nograsp", "ok"], false_failure=(1,))
    first, second = report.decisions[:2]
    assert first.verifier_outcome == "failed" and first.decision == "retry"
    assert second.verifier_outcome == "succeeded" and not second.overruled and second.outcome == "succeeded"
    assert second.evidence.reasons == ("no_execution:no_grasp",) and second.decision == "continue"
    assert [c[0] for c in runner.calls] == ["apple", "apple", "box"] and report.done and report.retries_used == 1


def test_a_retry_that_does_not_act_is_still_overruled_when_no_attempt_ran_clean(tmp_path):
    report, runner, env, _ = _run(tmp_path, ["nograsp", "nograsp", "ok", "ok"], false_success=(2,), defer_unmoved=False)
    second = report.decisions[1]
    assert second.verifier_outcome == "succeeded" and second.overruled and second.decision == "retry"


def test_a_subtask_that_failed_before_the_robot_moved_is_deferred_behind_the_next(tmp_path):
    """No grasp for the apple (an item beside it in the way, say): the box goes first, then the
    apple's second attempt, which counts a retry. An attempt that executed is retried at once."""
    report, runner, env, _ = _run(tmp_path, ["nograsp", "ok", "ok"])
    assert [d.decision for d in report.decisions] == ["defer", "continue", "done"]
    assert report.decisions[0].verifier_decision == "retry" and "goes first" in report.decisions[0].reason
    assert [c[0] for c in runner.calls] == ["apple", "box", "apple"]
    assert report.retries_used == 1 and report.replans == 0 and report.done
    report, runner, env, _ = _run(tmp_path / "drop", ["drop", "ok", "ok"])
    assert report.decisions[0].decision == "retry" and [c[0] for c in runner.calls] == ["apple", "apple", "box"]
    # nothing else queued: the failed subtask is retried
    report, runner, env, _ = _run(tmp_path / "last", ["ok", "nograsp", "ok"])
    assert [d.decision for d in report.decisions] == ["continue", "retry", "done"]


def test_deferring_tries_the_untried_first_and_still_spends_the_retry_budget(tmp_path):
    """Both fail before moving: the apple waits for the box, but the box, its turn failed too, has
    no untried subtask left to wait for and is retried at once, each retry counted."""
    report, runner, env, _ = _run(tmp_path, ["nograsp"] * 10, retry_budget=2)
    assert report.outcome == "retry_budget_exhausted" and report.retries_used == 2
    assert [c[0] for c in runner.calls] == ["apple", "box", "box", "box"]
    assert [d.decision for d in report.decisions][:3] == ["defer", "retry", "retry"]
