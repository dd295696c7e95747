"""The simulated VLM on a real simulated world: ground truth from MuJoCo segmentation, answers that lift."""

import cv2
import numpy as np
import pytest

from zerodex.capture import Capture
from zerodex.sim.sim_vlm import MissingGroundTruthError, SimulatedVLM
from zerodex.sim.sim_vlm.from_world import truth_from_ground_truth
from zerodex.vlm.queries import (
    QueryImage,
    RolesPlanQuery,
    ViewPointsQuery,
    point_targets_from_plan,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def world_truth():
    from zerodex.sim.cameras import default_rig
    from zerodex.sim.ground_truth import GroundTruth, object_truths, view_truth
    from zerodex.sim.objects import build_object
    from zerodex.sim.world import TABLE_TOP_Z_M, PlacedObject, build_world

    rig = default_rig(5)
    mug, plate = build_object("mug", "mug"), build_object("plate", "plate")
    other = build_object("mug", "distractor_0", rng=np.random.default_rng(3))
    placed = [
        PlacedObject(mug, (0.05, -0.12, TABLE_TOP_Z_M + mug.rest_height_m)),
        PlacedObject(plate, (0.15, 0.15, TABLE_TOP_Z_M + plate.rest_height_m)),
        PlacedObject(other, (0.20, -0.10, TABLE_TOP_Z_M + other.rest_height_m)),
    ]
    world = build_world(placed, rig, include_robot=False)
    renderer = world.renderer()
    views = {cam.name: view_truth(world, cam, renderer.render(world.data, cam.name, rgb=False, depth=False, segmentation=True).geom_ids) for cam in rig}
    objects = object_truths(world, {"mug": "mug", "plate": "plate", "distractor_0": "distractor"})
    gt = GroundTruth(
        "cluttered_precise_pick_place", 0, "put the mug on the plate", objects,
        {"target": ("mug",), "destination": ("plate",)}, {}, world.labels, views,
    )
    truth = truth_from_ground_truth(gt, rig)
    world.close()
    return truth, gt, rig


def images(truth):
    return tuple(QueryImage(v, pixels=np.zeros((4, 4, 3), np.uint8)) for v in truth.view_names)


def test_task_comes_from_the_scenario_spec(world_truth):
    truth, _, _ = world_truth
    task = truth.task
    assert (task.mode, task.target, task.destination, task.grasp_part, task.place_part) == ("pick", "mug", "plate", "grasp", "support")
    assert truth.distractors("mug") == ("distractor_0",)


def test_part_labels_match_the_world_segmentation(world_truth):
    truth, gt, _ = world_truth
    grasp = truth.object("mug").surface("grasp")
    assert gt.labels[grasp.labels[0]] == ("mug", "grasp")
    for view in truth.views:
        assert view.labels.shape == (480, 640)
        assert grasp.fraction_in(view.name) == pytest.approx(gt.views[view.name].visible_fraction[("mug", "grasp")])


def test_perfect_points_from_two_views_triangulate_near_the_part_centre(world_truth):
    truth, gt, rig = world_truth
    vlm = SimulatedVLM(truth, "perfect", seed=0)
    plan = vlm.ask_sync(RolesPlanQuery(instruction="put the mug on the plate", images=images(truth)))
    assert plan.target.name == "mug" and plan.destination.name == "plate"
    targets = point_targets_from_plan(plan)
    answers = {
        v: vlm.ask_sync(ViewPointsQuery(instruction="x", images=(QueryImage(v, pixels=np.zeros((4, 4, 3), np.uint8)),), targets=targets)).by_name()
        for v in truth.view_names
    }
    grasp_views = [v for v in truth.view_names if answers[v]["step0_grasp"] is not None]
    assert len(grasp_views) >= 2
    centre = gt.objects["mug"].part_centers_world["grasp"]
    a, b = grasp_views[:2]
    uv = [rig[v].yx_1000_to_pixels(np.array([answers[v]["step0_grasp"]]))[0] for v in (a, b)]
    X = cv2.triangulatePoints(rig[a].projection_matrix, rig[b].projection_matrix, uv[0].reshape(2, 1), uv[1].reshape(2, 1))
    X = (X[:3] / X[3]).ravel()
    assert np.linalg.norm(X - centre) < 0.03
    plate_pts = [answers[v]["step1_waypoint"] for v in truth.view_names]
    assert all(p is not None for p in plate_pts)


def test_default_noise_on_the_world_is_seeded_and_differs_by_view(world_truth):
    truth, _, _ = world_truth
    vlm = SimulatedVLM(truth, "default", seed=4)
    plan = vlm.ask_sync(RolesPlanQuery(instruction="x", images=images(truth)))
    targets = point_targets_from_plan(plan)
    queries = [ViewPointsQuery(instruction="x", images=(QueryImage(v, pixels=np.zeros((4, 4, 3), np.uint8)),), targets=targets) for v in truth.view_names]
    first = vlm.ask_many_sync(queries)
    again = SimulatedVLM(truth, "default", seed=4).ask_many_sync(list(reversed(queries)))
    assert first == list(reversed(again))
    assert len({str(a.by_name()["step0_grasp"]) for a in first}) == len(first)


def test_a_capture_is_refused_even_with_a_scene_document(world_truth):
    _, gt, rig = world_truth
    imgs = {c.name: np.zeros((c.height, c.width, 3), np.uint8) for c in rig}
    with pytest.raises(MissingGroundTruthError, match="simulated capture"):
        SimulatedVLM(Capture(rig, imgs, scene=gt.to_dict()))
    with pytest.raises(MissingGroundTruthError, match="is a capture"):
        SimulatedVLM(Capture(rig, imgs))
