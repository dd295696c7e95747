"""The seeded person on a real scene: reserves start off stage, a removal forces the simulated verifier to replan,
and the verifier's answers follow the truth with the profile's error rates."""

import numpy as np
import pytest


from zerodex.sim.long_horizon_env import LongHorizonSimEnv
from zerodex.sim.sim_vlm.long_horizon import answer_task_verify, observe_long_horizon
from zerodex.sim.sim_vlm.profile import load_profile
from zerodex.vlm.long_horizon import AttemptRecord, TaskVerifyQuery
from zerodex.vlm.queries import QueryImage

pytestmark = pytest.mark.slow  # one scene built and rendered: about 30 s on 2 shared cores


@pytest.fixture(scope="module")
def env():
    e = LongHorizonSimEnv("organize_objects", 100, perturb=True, views=1, width=160, height=120)
    yield e
    e.close()


def _query(truth, plan, current, queue, attempt=0, **kw):
    img = (QueryImage(truth.scene.view_names[0], np.zeros((120, 160, 3), np.uint8)),)
    return TaskVerifyQuery(instruction=truth.goal, images=img, original_plan=plan, current_task=current, queue=queue,
                           history=tuple(AttemptRecord(instruction="x", outcome="failed", decision="retry") for _ in range(attempt)), **kw)


def test_reserve_starts_off_stage_and_a_removal_forces_a_replan(env):
    truth = observe_long_horizon(env.scene)
    by = {s.objects[0]: s for s in truth.subtasks}
    assert not by["extra_fruit"].in_play and all(by[n].in_play for n in ("fruit_0", "fruit_1", "item_0", "item_1"))
    plan = tuple(s.as_subtask() for s in truth.subtasks if s.in_play)
    profile = load_profile("default")
    before = answer_task_verify(truth, profile, 0, _query(truth, plan, plan[0], plan[1:]))
    assert before.decision == "retry" and before.last_outcome == "failed"  # nothing was attempted: fruit_0 not placed

    env.perturber.kind, env.perturber.at_attempt = "remove_object", 1
    change = env.after_attempt(1)
    assert change is not None and change.kind == "remove_object" and change.object != "extra_fruit"
    assert change.to_world[2] < 0.5  # on the floor, off the table
    truth = observe_long_horizon(env.scene)
    gone = {s.objects[0]: s for s in truth.subtasks}[change.object]
    assert not gone.in_play
    current = next(t for t in plan if t.object != change.object)
    after = answer_task_verify(truth, profile, 0, _query(truth, plan, current, tuple(t for t in plan if t is not current)))
    assert after.decision == "replan"
    assert change.object not in [t.object for t in after.tasks]
    assert any(o.name == change.object and o.state == "gone" for o in after.objects)
    assert env.after_attempt(2) is None  # one event per episode


def test_false_success_rate_follows_the_profile(env):
    truth = observe_long_horizon(env.scene)
    plan = tuple(s.as_subtask() for s in truth.subtasks if s.in_play and not s.done)
    base = load_profile("long_horizon")
    rates = {}
    for p in (0.0, 0.3, 1.0):
        prof = base.model_copy(update={"long_horizon": base.long_horizon.model_copy(update={"false_success_probability": p})})
        said = [answer_task_verify(truth, prof, 0, _query(truth, plan, plan[0], plan[1:], attempt=k, retry_budget=400,
                                                          retries_used=0)).last_outcome
                for k in range(300)]
        rates[p] = said.count("succeeded") / len(said)
    assert rates[0.0] == 0.0 and rates[1.0] == 1.0
    assert abs(rates[0.3] - 0.3) < 0.08
