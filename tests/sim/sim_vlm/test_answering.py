"""Each query kind's simulated answer: seeded, view-dependent, following the profile."""

from collections import Counter

import numpy as np
import pytest

from zerodex.sim.sim_vlm.answering import answer_query, confused_surface
from zerodex.sim.sim_vlm.errors import SimVLMError
from zerodex.sim.sim_vlm.pointing import visible_centre_px
from zerodex.sim.sim_vlm.profile import load_profile
from zerodex.sim.sim_vlm.rng import query_rng
from zerodex.sim.sim_vlm.truth import SimTruth, TaskTruth
from zerodex.vlm.queries import (
    GraspAffordanceQuery,
    LongHorizonQuery,
    Marker,
    PointTarget,
    QueryImage,
    RayVoteQuery,
    ReferencePointsQuery,
    RolesPlanQuery,
    ViewPointsQuery,
    point_targets_from_plan,
)

from .sim_vlm_toy import PICK_TASK, build_truth, toy_cameras

DEFAULT = load_profile("default")
PERFECT = load_profile("perfect")
HARD = load_profile("hard")


def img(view: str, overlay: str | None = None) -> QueryImage:
    return QueryImage(view, pixels=np.zeros((4, 4, 3), np.uint8), overlay=overlay)


def roles_query(truth: SimTruth) -> RolesPlanQuery:
    return RolesPlanQuery(instruction=truth.task.instruction, images=tuple(img(v) for v in truth.view_names))


def grasp_target(truth: SimTruth):
    plan = answer_query(truth, PERFECT, 0, roles_query(truth))
    return point_targets_from_plan(plan)


def test_roles_plan_names_roles_best_view_and_a_pick_plan(toy_truth):
    plan = answer_query(toy_truth, DEFAULT, 0, roles_query(toy_truth))
    assert roles_query(toy_truth).answer_problems(plan) == []
    assert plan.need_tool is False and plan.tool is None
    assert plan.target.name == "mug_0" and plan.destination.name == "tray_0"
    assert "occluded" not in plan.target.visible_in and "front" in plan.target.visible_in
    assert plan.best_view == "front"  # where mug_0's grasp part is most visible
    assert [s.label for s in plan.plan] == ["GRASP", "WAYPOINT", "RELEASE"]


def test_best_view_is_where_the_grasp_part_is_most_visible_among_the_asked_views(toy_truth):
    q = RolesPlanQuery(instruction="x", images=(img("occluded"), img("left")))
    assert answer_query(toy_truth, DEFAULT, 0, q).best_view == "left"


def test_tool_mode_plan_has_a_functional_tip_target(toy_truth):
    task = TaskTruth(instruction="push the box with the mug", mode="tool", tool="mug_0", target="box_0", tip_part="body")
    truth = SimTruth(toy_truth.views, toy_truth.objects, task)
    plan = answer_query(truth, DEFAULT, 0, roles_query(truth))
    assert plan.need_tool and plan.tool.name == "mug_0" and plan.target.name == "box_0"
    targets = point_targets_from_plan(plan)
    assert [t.label for t in targets] == ["GRASP", "FUNCTIONAL_TIP", "APPLY_ACTION"]
    ans = answer_query(truth, PERFECT, 0, ReferencePointsQuery(instruction="x", images=(img("front"),), targets=targets))
    front = truth.view("front")
    tip = ans.by_name()["step0_functional_tip"]
    uv = front.camera.yx_1000_to_pixels(np.array([tip]))[0]
    assert front.label_at(uv) == 2  # the mug's body, its "tip" in this task


def test_hard_profile_injects_plan_errors_at_about_its_rates(toy_truth):
    q = roles_query(toy_truth)
    answers = [answer_query(toy_truth, HARD, s, q) for s in range(400)]
    wrong_mode = sum(a.need_tool for a in answers) / len(answers)
    swapped = sum(a.target.name == "tray_0" for a in answers) / len(answers)
    wrong_view = sum(a.best_view != "front" for a in answers) / len(answers)
    for rate in (wrong_mode, swapped, wrong_view):
        assert 0.015 < rate < 0.10
    assert all(q.answer_problems(a) == [] for a in answers)
    assert all(answer_query(toy_truth, DEFAULT, s, q).best_view == "front" for s in range(50))


def test_points_are_seeded_and_view_dependent(toy_truth):
    targets = grasp_target(toy_truth)
    def ask(seed, view):
        q = ViewPointsQuery(instruction="x", images=(img(view),), targets=targets)
        return answer_query(toy_truth, DEFAULT, seed, q).by_name()["step0_grasp"]
    assert ask(3, "front") == ask(3, "front")
    assert ask(3, "front") != ask(4, "front")
    # The answer in each view is near the centre of the grasp part's visible portion in that view.
    for view in ("front", "left"):
        v = toy_truth.view(view)
        centre = visible_centre_px(v.mask(toy_truth.object("mug_0").surface("grasp").labels))
        answers = [ask(s, view) for s in range(60)]
        pts = np.array([v.camera.yx_1000_to_pixels(np.array([a]))[0] if a is not None else [np.inf, np.inf] for a in answers])
        near = np.linalg.norm(pts - centre, axis=1) < 30
        assert near.mean() > 0.85  # 5 % distractor confusion aside
    # And in the view where the grasp part is hidden, null or the occluder (the box), never the part.
    occ = toy_truth.view("occluded")
    answers = [ask(s, "occluded") for s in range(200)]
    labels = Counter(None if a is None else occ.label_at(occ.camera.yx_1000_to_pixels(np.array([a]))[0]) for a in answers)
    assert labels[None] > 40 and labels[5] > 80 and labels[1] == 0


def test_reference_points_are_never_null_even_for_an_occluded_part(toy_truth):
    targets = grasp_target(toy_truth)
    q = ReferencePointsQuery(instruction="x", images=(img("occluded"),), targets=targets)
    for seed in range(30):
        ans = answer_query(toy_truth, PERFECT, seed, q)
        assert q.answer_problems(ans) == []


def test_distractor_confusion_rate_and_target(toy_truth):
    grasp = toy_truth.object("mug_0").surface("grasp")
    hits = [confused_surface(toy_truth, DEFAULT, grasp, query_rng(s, "d")).key for s in range(4000)]
    counts = Counter(hits)
    assert set(counts) == {"mug_0/grasp", "mug_1/grasp"}
    assert counts["mug_1/grasp"] / len(hits) == pytest.approx(0.05, abs=0.012)
    box = toy_truth.object("box_0").whole  # no other box: never confused
    assert all(confused_surface(toy_truth, HARD, box, query_rng(s, "d")) is box for s in range(200))


def test_confusion_moves_all_points_of_an_object_in_one_query(toy_truth):
    both = (
        PointTarget(name="a", step_index=0, label="GRASP", description="the grasp of mug_0"),
        PointTarget(name="b", step_index=0, label="GRASP", description="the body of mug_0"),
    )
    front = toy_truth.view("front")
    always = DEFAULT.model_copy(update={"distractor": DEFAULT.distractor.model_copy(update={"probability": 1.0})})
    ans = answer_query(toy_truth, always.model_copy(update={"point": PERFECT.point}), 0, ViewPointsQuery(instruction="x", images=(img("front"),), targets=both))
    labels = {n: front.label_at(front.camera.yx_1000_to_pixels(np.array([p]))[0]) for n, p in ans.by_name().items()}
    assert labels == {"a": 3, "b": 4}  # mug_1's grasp and body


def test_ray_vote_picks_markers_nearest_the_visible_centre_best_first(toy_truth):
    target = grasp_target(toy_truth)[0]
    front = toy_truth.view("front")
    centre = visible_centre_px(front.mask((1,)))
    offsets = np.array([[0.0, 60.0], [0.0, 2.0], [0.0, -25.0], [0.0, 10.0], [0.0, 120.0]])
    uv = centre + offsets
    markers = tuple(Marker(index=10 + i, yx_1000=list(front.camera.pixels_to_yx_1000(uv[i : i + 1])[0])) for i in range(5))
    q = RayVoteQuery(instruction="x", images=(img("front", "markers"),), target=target, markers=markers, top_m=3)
    ans = answer_query(toy_truth, PERFECT, 0, q)
    assert ans.candidates == [11, 13, 12] and q.answer_problems(ans) == []
    assert answer_query(toy_truth, PERFECT, 0, q.model_copy(update={"top_m": 1})).candidates == [11]
    occluded = RayVoteQuery(instruction="x", images=(img("occluded", "markers"),), target=target, markers=markers)
    none = answer_query(toy_truth, PERFECT, 0, occluded)
    assert none.candidates == [] and none.reasoning


def test_grasp_affordance_box_contains_its_point_and_bounds_the_visible_part(toy_truth):
    q = GraspAffordanceQuery(instruction="x", images=(img("left"),), object_description="the mug mug_0", part_description="its grasp")
    left = toy_truth.view("left")
    ans = answer_query(toy_truth, PERFECT, 0, q)
    y1, x1, y2, x2 = ans.box_2d
    assert y1 <= ans.point[0] <= y2 and x1 <= ans.point[1] <= x2
    vs, us = np.nonzero(left.mask((1,)))
    (ey1, ex1), (ey2, ex2) = left.camera.pixels_to_yx_1000(np.array([[us.min() - 0.5, vs.min() - 0.5], [us.max() + 0.5, vs.max() + 0.5]]))
    np.testing.assert_allclose(ans.box_2d, [ey1, ex1, ey2, ex2])
    hidden = answer_query(toy_truth, PERFECT, 0, q.model_copy(update={"images": (img("occluded"),)}))
    assert hidden.point is None and hidden.box_2d is None


def test_long_horizon_plans_then_verifies_from_the_success_check(toy_truth):
    task = TaskTruth(**{**PICK_TASK.__dict__, "subtasks": ("pick the mug", "place it on the tray"), "success": True})
    truth = SimTruth(toy_truth.views, toy_truth.objects, task)
    images = tuple(img(v) for v in truth.view_names)
    plan = answer_query(truth, DEFAULT, 0, LongHorizonQuery(instruction="x", images=images, phase="plan"))
    assert plan.tasks == ["pick the mug", "place it on the tray"] and plan.decision == "continue"
    step = LongHorizonQuery(instruction="x", images=images, phase="verify", current_task="pick the mug")
    assert answer_query(truth, DEFAULT, 0, step).decision == "continue"
    last = step.model_copy(update={"completed": ("pick the mug",), "current_task": "place it on the tray"})
    assert answer_query(truth, DEFAULT, 0, last).decision == "done"
    failed = SimTruth(truth.views, truth.objects, TaskTruth(**{**task.__dict__, "success": False}))
    retry = answer_query(failed, DEFAULT, 0, last)
    assert retry.decision == "retry" and retry.tasks == ["place it on the tray"]
    spent = last.model_copy(update={"retries_used": 4})
    assert answer_query(failed, DEFAULT, 0, spent).decision == "replan"
    for q, a in ((step, answer_query(truth, DEFAULT, 0, step)), (spent, answer_query(failed, DEFAULT, 0, spent))):
        assert q.answer_problems(a) == []


def test_unknown_view_and_missing_task_are_refused(toy_truth):
    with pytest.raises(SimVLMError, match="no view named 'top'"):
        answer_query(toy_truth, DEFAULT, 0, ViewPointsQuery(instruction="x", images=(img("top"),), targets=grasp_target(toy_truth)))
    no_task = build_truth(toy_cameras())
    with pytest.raises(SimVLMError, match="no task"):
        answer_query(no_task, DEFAULT, 0, roles_query(toy_truth).model_copy())


def test_a_changed_scene_gets_fresh_noise_and_a_rebuilt_one_the_same(toy_truth):
    from dataclasses import replace

    from .sim_vlm_toy import TOY_PARTS

    targets = grasp_target(toy_truth)
    q = ViewPointsQuery(instruction="x", images=(img("front"),), targets=targets)
    same = build_truth(toy_cameras(), task=PICK_TASK)
    assert same.seed_key.digest == toy_truth.seed_key.digest
    assert answer_query(same, DEFAULT, 0, q) == answer_query(toy_truth, DEFAULT, 0, q)
    moved = tuple(replace(p, centre_world=(0.5, 0.3, 0.01)) if p.object_name == "tray_0" else p for p in TOY_PARTS)
    changed = build_truth(toy_cameras(), moved, task=PICK_TASK)
    front, front_changed = toy_truth.view("front"), changed.view("front")
    noise = [
        np.array(front_changed.camera.yx_1000_to_pixels(np.array([answer_query(t, DEFAULT, 0, q).by_name()["step0_grasp"]]))[0])
        - t.view("front").visible_centre((1,))
        for t in (toy_truth, changed)
    ]
    assert front.visible_centre((1,)) == pytest.approx(front_changed.visible_centre((1,)))  # the mug did not move
    assert not np.allclose(noise[0], noise[1])


def test_affordance_hint_on_the_object_prevents_confusion_and_on_a_distractor_misleads(toy_truth):
    front = toy_truth.view("front")
    always = DEFAULT.model_copy(update={"distractor": DEFAULT.distractor.model_copy(update={"probability": 1.0}), "point": PERFECT.point})
    base = GraspAffordanceQuery(instruction="x", images=(img("front"),), object_description="mug_0", part_description="grasp")

    def labels_of(ans):
        return front.label_at(front.camera.yx_1000_to_pixels(np.array([ans.point]))[0])

    def hint_on(label):
        return list(front.camera.pixels_to_yx_1000(front.visible_centre((label,))[None, :])[0])

    assert labels_of(answer_query(toy_truth, always, 0, base)) == 3  # confused with mug_1 without a hint
    on_mug0 = base.model_copy(update={"hint_yx_1000": hint_on(2)})
    assert labels_of(answer_query(toy_truth, always, 0, on_mug0)) == 1
    on_mug1 = base.model_copy(update={"hint_yx_1000": hint_on(4)})
    assert labels_of(answer_query(toy_truth, PERFECT, 0, on_mug1)) == 3
    on_tray = base.model_copy(update={"hint_yx_1000": hint_on(6)})
    assert labels_of(answer_query(toy_truth, PERFECT, 0, on_tray)) == 1  # another category: hint ignored
