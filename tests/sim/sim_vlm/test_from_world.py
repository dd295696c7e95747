"""The simulated VLM on `make_scene` worlds: truth from MuJoCo segmentation, answers that lift to the targets."""

import numpy as np
import pytest

from zerodex.sim.sim_vlm import MissingGroundTruthError, SimulatedVLM
from zerodex.vlm.queries import (
    QueryImage,
    RolesPlanQuery,
    ViewPointsQuery,
    point_targets_from_plan,
)

pytestmark = pytest.mark.slow

#: Point target name -> the scenario evaluation target it should land on.
EVALUATION_TARGET = {
    "step0_grasp": "grasp",
    "step0_functional_tip": "functional_tip",
    "step1_apply_action": "tool_action",
    "step1_waypoint": "destination",
    "step2_waypoint": "destination",  # a sweep's stroke ends in the dustpan
}


@pytest.fixture(scope="module")
def pick_scene():
    from zerodex.sim.scene import make_scene

    scene = make_scene("cluttered_precise_pick_place", seed=0)
    yield scene
    scene.close()


@pytest.fixture(scope="module")
def tool_scene():
    from zerodex.sim.scene import make_scene

    scene = make_scene("broom_clean", seed=0)
    yield scene
    scene.close()


@pytest.fixture(scope="module")
def pick_truth(pick_scene):
    return SimulatedVLM(pick_scene).truth


@pytest.fixture(scope="module")
def pick_capture(pick_scene):
    return pick_scene.capture(depth=False)


def images(views) -> tuple[QueryImage, ...]:
    return tuple(QueryImage(v, pixels=np.zeros((4, 4, 3), np.uint8)) for v in views)


def ask_all_views(vlm: SimulatedVLM):
    views = vlm.truth.view_names
    plan = vlm.ask_sync(RolesPlanQuery(instruction="x", images=images(views)))
    targets = point_targets_from_plan(plan)
    answers = vlm.ask_many_sync([ViewPointsQuery(instruction="x", images=(img,), targets=targets) for img in images(views)])
    return plan, targets, dict(zip(views, (a.by_name() for a in answers)))


def triangulate(rig, points_by_view: dict[str, list[float]]) -> np.ndarray:
    """Linear triangulation of VLM [y, x] answers in several views (pinhole, no distortion)."""
    rows = []
    for view, yx in points_by_view.items():
        u, v = rig[view].yx_1000_to_pixels(np.array([yx]))[0]
        P = rig[view].projection_matrix
        rows += [u * P[2] - P[0], v * P[2] - P[1]]
    X = np.linalg.svd(np.array(rows))[2][-1]
    return X[:3] / X[3]


def test_pick_scene_task_and_labels_come_from_the_scenario(pick_scene, pick_truth):
    truth = pick_truth
    task = truth.task
    assert (task.mode, task.target, task.destination, task.grasp_part, task.place_part) == ("pick", "mug", "plate", "grasp", "support")
    assert task.success is False
    gt = pick_scene.ground_truth()
    grasp = truth.object("mug").surface("grasp")
    assert gt.labels[grasp.labels[0]] == ("mug", "grasp")
    assert truth.object("plate").surface("support").aim == "region"
    for view in truth.views:
        assert grasp.fraction_in(view.name) == pytest.approx(gt.views[view.name].visible_fraction[("mug", "grasp")])


@pytest.mark.parametrize("which", ["pick_scene", "tool_scene"])
def test_perfect_points_triangulate_onto_the_evaluation_targets(which, request):
    scene = request.getfixturevalue(which)
    vlm = SimulatedVLM(request.getfixturevalue("pick_truth") if which == "pick_scene" else scene, "perfect", seed=0)
    plan, targets, answers = ask_all_views(vlm)
    targets_world = scene.ground_truth().targets_world
    assert plan.need_tool is (which == "tool_scene")
    checked = 0
    for target in targets:
        seen = {v: a[target.name] for v, a in answers.items() if a[target.name] is not None}
        assert len(seen) >= 3, target.name
        X = triangulate(scene.rig, seen)
        assert np.linalg.norm(X - targets_world[EVALUATION_TARGET[target.name]]) < 0.035, target.name
        checked += 1
    assert checked == len(targets) >= 2


def test_default_noise_on_a_scene_is_seeded_and_differs_by_view(pick_truth):
    truth = pick_truth
    _, _, first = ask_all_views(SimulatedVLM(truth, "default", seed=4))
    _, _, again = ask_all_views(SimulatedVLM(truth, "default", seed=4))
    _, _, other = ask_all_views(SimulatedVLM(truth, "default", seed=5))
    assert first == again and first != other
    grasps = [str(a["step0_grasp"]) for a in first.values()]
    assert len(set(grasps)) == len(grasps)


def test_a_simulated_capture_is_answered_from_its_rebuilt_scene(pick_capture, pick_truth):
    rebuilt = SimulatedVLM(pick_capture, "default", seed=2)
    assert rebuilt.truth.seed_key.digest == pick_truth.seed_key.digest
    assert ask_all_views(rebuilt)[2] == ask_all_views(SimulatedVLM(pick_truth, "default", seed=2))[2]


def test_the_seed_key_holds_scenario_seed_and_poses_not_the_rendering(pick_scene, pick_truth):
    from zerodex.sim.sim_vlm.from_world import truth_from_ground_truth
    from zerodex.sim.sim_vlm.seed_key import POSITION_PRECISION_M

    key = pick_truth.seed_key
    assert (key.scenario, key.episode_seed) == ("cluttered_precise_pick_place", 0)
    assert set(key.T_world_obj) == set(pick_scene.world.objects)
    shadowed = pick_scene.ground_truth(pick_scene.render(depth=False, shadows=True))
    assert truth_from_ground_truth(shadowed, pick_scene.rig).seed_key.digest == key.digest
    T = pick_scene.world.T_world_obj("mug")
    moved = T.copy()
    moved[0, 3] += 3 * POSITION_PRECISION_M
    try:
        pick_scene.world.set_object_pose("mug", moved)
        assert SimulatedVLM(pick_scene).truth.seed_key.digest != key.digest
    finally:
        pick_scene.world.set_object_pose("mug", T)
    assert SimulatedVLM(pick_scene).truth.seed_key.digest == key.digest


def test_a_capture_without_simulator_ground_truth_is_refused(pick_scene, pick_capture):
    from zerodex.capture import Capture

    real = Capture(pick_scene.rig, {c.name: np.zeros((c.height, c.width, 3), np.uint8) for c in pick_scene.rig}, instruction="x")
    with pytest.raises(MissingGroundTruthError, match="without simulator ground truth"):
        SimulatedVLM(real)
    saved = pick_capture
    images = dict(saved.images)
    images[pick_scene.rig.names[0]] = np.full_like(images[pick_scene.rig.names[0]], 255)
    edited = Capture(saved.rig, images, instruction=saved.instruction, scene=saved.scene)
    with pytest.raises(MissingGroundTruthError, match="cannot recover the simulator ground truth.*does not match"):
        SimulatedVLM(edited)


@pytest.mark.parametrize(
    "scenario, tool, target, apply_part",
    [("hammer", "hammer", "peg", "top"), ("wok_toss", "wok", "food", "body")],
)
def test_the_tool_scenarios_plan_grasps_the_handle_and_acts_with_their_skill(scenario, tool, target, apply_part):
    from zerodex.sim.scene import make_scene
    from zerodex.sim.sim_vlm.from_world import truth_from_source
    from zerodex.sim.sim_vlm.plans import plan_steps

    scene = make_scene(scenario, 0, n_cameras=2, width=160, height=120, include_robot=False)
    task = truth_from_source(scene).task
    scene.close()
    assert (task.mode, task.recipe, task.tool, task.target, task.tip_part) == ("tool", scenario, tool, target, "functional_tip")
    steps = [(s.label, s.object_name, s.part_name) for s in plan_steps(task)]
    assert steps == [("GRASP", tool, "grasp"), ("APPLY_ACTION", target, apply_part), ("HOLD", target, apply_part)]


def test_a_sweep_ends_at_its_destination_and_a_toss_does_not(tool_scene):
    """The broom carries the debris into the dustpan (its success asks for them there); the wok's
    food stays in the wok, not in the stove the scenario names as its destination."""
    from zerodex.sim.scene import make_scene

    assert SimulatedVLM(tool_scene).truth.task.ends_at_destination is True
    wok = make_scene("wok_toss", seed=0)
    try:
        task = SimulatedVLM(wok).truth.task
        assert task.destination == "stove" and task.ends_at_destination is False
    finally:
        wok.close()
