"""SimulatedVLM behind the vlm backend interface: labelled as simulated, seeded, order-independent."""

import asyncio
import random

import numpy as np
import pytest

from zerodex.sim.sim_vlm.backend import SimulatedVLM
from zerodex.sim.sim_vlm.errors import MissingGroundTruthError
from zerodex.sim.sim_vlm.profile import load_profile
from zerodex.vlm.errors import VLMConfigError, VLMQueryError
from zerodex.vlm.queries import (
    GraspAffordanceQuery,
    LongHorizonQuery,
    Marker,
    QueryImage,
    RayVoteQuery,
    ReferencePointsQuery,
    RolesPlanQuery,
    ViewPointsQuery,
    point_targets_from_plan,
)


def img(view: str, overlay: str | None = None) -> QueryImage:
    return QueryImage(view, pixels=np.zeros((4, 4, 3), np.uint8), overlay=overlay)


def all_kinds(truth) -> list:
    views = truth.view_names
    plan = SimulatedVLM(truth, "perfect").ask_sync(RolesPlanQuery(instruction="x", images=tuple(img(v) for v in views)))
    targets = point_targets_from_plan(plan)
    markers = tuple(Marker(index=i, yx_1000=[100.0 + 40 * i, 300.0 + 20 * i]) for i in range(12))
    queries = [RolesPlanQuery(instruction="x", images=tuple(img(v) for v in views))]
    queries.append(ReferencePointsQuery(instruction="x", images=(img(plan.best_view),), targets=targets))
    queries += [ViewPointsQuery(instruction="x", images=(img(v),), targets=targets) for v in views]
    queries += [RayVoteQuery(instruction="x", images=(img(v, "markers"),), target=targets[0], markers=markers) for v in views]
    queries += [GraspAffordanceQuery(instruction="x", images=(img(v),), object_description="mug_0", part_description="grasp") for v in views]
    queries.append(LongHorizonQuery(instruction="x", images=tuple(img(v) for v in views), phase="plan"))
    return queries


def test_backend_reads_as_simulated_with_its_profile_and_seed(toy_truth):
    vlm = SimulatedVLM(toy_truth, "hard", seed=5)
    assert vlm.name == "sim" and vlm.model == "sim:hard"
    settings = vlm.settings()
    assert settings["seed"] == 5 and settings["profile"]["name"] == "hard"
    assert SimulatedVLM(toy_truth).model == "sim:default"
    assert SimulatedVLM(toy_truth, load_profile("perfect")).model == "sim:perfect"


def test_backend_answers_every_query_kind_with_answers_that_fit(toy_truth):
    queries = all_kinds(toy_truth)
    assert {q.kind for q in queries} == {"roles_plan", "reference_points", "view_points", "ray_vote", "grasp_affordance", "long_horizon"}
    vlm = SimulatedVLM(toy_truth, "default", seed=1)
    answers = vlm.ask_many_sync(queries)
    for q, a in zip(queries, answers):
        assert isinstance(a, q.answer_type) and q.answer_problems(a) == []


def test_answers_do_not_depend_on_call_order_or_concurrency(toy_truth):
    queries = all_kinds(toy_truth)
    vlm = SimulatedVLM(toy_truth, "hard", seed=11)
    in_order = vlm.ask_many_sync(queries, concurrency=1)
    perm = list(range(len(queries)))
    random.Random(0).shuffle(perm)
    shuffled = vlm.ask_many_sync([queries[i] for i in perm], concurrency=8)
    by_index = {i: a for i, a in zip(perm, shuffled)}
    assert [by_index[i] for i in range(len(queries))] == in_order
    one_by_one = [SimulatedVLM(toy_truth, "hard", seed=11).ask_sync(q) for q in reversed(queries)]
    assert list(reversed(one_by_one)) == in_order


def test_same_seed_same_answers_other_seed_other_answers(toy_truth):
    queries = [q for q in all_kinds(toy_truth) if q.kind == "view_points"]
    a = SimulatedVLM(toy_truth, seed=2).ask_many_sync(queries)
    b = SimulatedVLM(toy_truth, seed=2).ask_many_sync(queries)
    c = SimulatedVLM(toy_truth, seed=3).ask_many_sync(queries)
    assert a == b and a != c


@pytest.mark.parametrize("capture", [{"rgb": np.zeros((4, 4, 3))}, None, "runs/capture_0"])
def test_capture_without_ground_truth_is_refused_with_a_typed_error(capture):
    with pytest.raises(MissingGroundTruthError, match="no simulator ground truth") as info:
        SimulatedVLM(capture)
    assert isinstance(info.value, VLMConfigError)


def test_bad_profile_or_seed_is_a_config_error(toy_truth):
    with pytest.raises(VLMConfigError, match="unknown simulated-VLM profile 'nope'"):
        SimulatedVLM(toy_truth, "nope")
    with pytest.raises(VLMConfigError, match="seed"):
        SimulatedVLM(toy_truth, seed=-1)


def test_query_for_an_unknown_view_is_a_query_error(toy_truth):
    q = next(q for q in all_kinds(toy_truth) if q.kind == "view_points")
    bad = ViewPointsQuery(instruction="x", images=(img("ceiling"),), targets=q.targets)
    with pytest.raises(VLMQueryError, match="no view named 'ceiling'"):
        SimulatedVLM(toy_truth).ask_sync(bad)


def test_latency_model_sleeps_a_seeded_time_per_query_and_is_off_by_default(toy_truth, monkeypatch):
    slept: list[float] = []

    async def fake_sleep(seconds: float) -> None:
        slept.append(seconds)

    monkeypatch.setattr(asyncio, "sleep", fake_sleep)
    queries = all_kinds(toy_truth)
    SimulatedVLM(toy_truth, seed=0).ask_many_sync(queries)
    assert slept == []
    base = load_profile("default")
    timed = base.model_copy(update={"latency": base.latency.model_copy(update={"enabled": True, "mean_s": 0.5, "jitter_s": 0.1})})
    SimulatedVLM(toy_truth, timed, seed=0).ask_many_sync(queries, concurrency=1)
    first = list(slept)
    assert len(first) == len(queries) and all(0.4 <= s <= 0.6 for s in first) and len(set(first)) > 1
    slept.clear()
    SimulatedVLM(toy_truth, timed, seed=0).ask_many_sync(queries, concurrency=1)
    assert slept == first


def test_truth_can_be_replaced_when_the_scene_changes(toy_truth):
    vlm = SimulatedVLM(toy_truth)
    vlm.truth = toy_truth
    with pytest.raises(MissingGroundTruthError):
        vlm.truth = object()
