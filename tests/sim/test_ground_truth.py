"""Ground truth: part annotations registered with the renders, visible fractions, targets, JSON."""

import json

import numpy as np
import pytest

from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.rig import Rig
from zerodex.sim.ground_truth import object_truths, view_truth
from zerodex.sim.objects import build_object
from zerodex.sim.scene import make_scene
from zerodex.sim.world import TABLE_TOP_Z_M, PlacedObject, build_world

W, H = 160, 120


@pytest.fixture(scope="module")
def scene():
    s = make_scene("pour_kettle", 1, n_cameras=3, width=W, height=H)
    views = s.render()
    yield s, views, s.ground_truth(views)
    s.close()


def test_part_annotations_lie_on_their_parts(scene):
    s, views, gt = scene
    checked = 0
    for name, obj in gt.objects.items():
        model = obj.model
        for part in obj.part_names:
            if part in ("opening", "support"):
                # a region's centre lies inside its region box, in the object's frame
                c_obj = (gt.objects[name].part_centers_world[part] - obj.T_world_obj[:3, 3]) @ obj.T_world_obj[:3, :3]
                assert model.region(part).contains_obj(c_obj[None])[0]
                continue
            # the part's centre lies within the part's own world bounding box
            mesh = obj.part_mesh_world(part)
            lo, hi = mesh.bounds
            c = obj.part_centers_world[part]
            assert np.all(c >= lo - 1e-3) and np.all(c <= hi + 1e-3), (name, part)
            for cam_name, view in views.items():
                vt = gt.views[cam_name]
                if vt.visible_fraction[(name, part)] < 0.5 or vt.unoccluded_px[(name, part)] < 20:
                    continue
                # the part's centre projects inside the box of the pixels the render shows for the part
                seen = np.isin(view.geom_ids, s.world.part_geom_ids(name, part))
                rows, cols = np.nonzero(seen)
                u, v = s.rig[cam_name].project(c[None]).uv_px[0]
                assert cols.min() - 2 <= u <= cols.max() + 2 and rows.min() - 2 <= v <= rows.max() + 2, (name, part, cam_name)
                # and every pixel the render shows for the part lies in the projection of the part's mesh
                assert vt.visible_px[(name, part)] <= vt.unoccluded_px[(name, part)] * 1.02 + 2
                checked += 1
    assert checked >= 5


def test_targets_are_the_named_part_centres(scene):
    s, _, gt = scene
    spec = s.scenario.spec
    for tname, t in spec.targets.items():
        (obj,) = t.objects
        assert np.allclose(gt.targets_world[tname], gt.objects[obj].part_centers_world[t.part])
    assert gt.roles == {"tool": ("kettle",), "destination": ("mug",)}


def test_ground_truth_document_is_plain_json(scene):
    _, _, gt = scene
    doc = json.loads(json.dumps(gt.to_dict(), allow_nan=False))
    assert doc["scenario"] == "pour_kettle" and doc["seed"] == 1
    assert set(doc["objects"]) == set(gt.objects)
    assert doc["labels"][0] == ["background", ""]
    mesh = gt.objects["kettle"].mesh_world()
    assert np.allclose(mesh.vertices.mean(axis=0), gt.objects["kettle"].T_world_obj[:3, 3], atol=0.15)


def test_occlusion_lowers_the_visible_fraction():
    K = intrinsics_from_vertical_fov(W, H, np.radians(60))
    target_xy = np.array([0.05, 0.0])
    eye = np.array([0.55, 0.0, TABLE_TOP_Z_M + 0.12])
    cam = Camera("probe", K, W, H, T_world_cam_look_at(eye, np.array([0.05, 0.0, TABLE_TOP_Z_M + 0.05])))
    rig = Rig((cam,))
    box = build_object("can", "box")
    wall = build_object("book", "wall")  # lies flat: occludes nothing from this low camera
    placed_clear = [
        PlacedObject(box, (*target_xy, TABLE_TOP_Z_M + box.rest_height_m)),
        PlacedObject(wall, (-0.25, 0.3, TABLE_TOP_Z_M + wall.rest_height_m)),
    ]
    tall = build_object("bottle", "occluder")
    placed_occluded = [
        PlacedObject(box, (*target_xy, TABLE_TOP_Z_M + box.rest_height_m)),
        PlacedObject(tall, (0.30, 0.0, TABLE_TOP_Z_M + tall.rest_height_m)),
    ]
    fractions = []
    for placed in (placed_clear, placed_occluded):
        world = build_world(placed, rig, include_robot=False)
        r = world.renderer()
        vt = view_truth(world, cam, r.render(world.data, "probe", rgb=False, depth=False, segmentation=True).geom_ids)
        fractions.append(vt.visible_fraction[("box", "body")])
        assert object_truths(world, {})["box"].category == "can"
        world.close()
    clear, occluded = fractions
    assert clear > 0.97
    assert occluded < clear - 0.1


# ---------------------------------------------------------------------------- success and histories
from zerodex.sim.errors import SimError  # noqa: E402
from zerodex.sim.ground_truth import (  # noqa: E402
    PoseHistory,
    PoseRecorder,
    condition_summary,
    evaluate_success,
    instances_of,
)


@pytest.fixture(scope="module")
def wok_scene():
    s = make_scene("wok_toss", 2, n_cameras=1, width=64, height=48, include_robot=False)
    yield s
    s.close()


def _static_history(scene, n=40, dt=0.01):
    names = list(scene.world.objects)
    return {n_: np.repeat(scene.world.T_world_obj(n_)[None], n, axis=0) for n_ in names}, np.arange(n) * dt


def _lift(T_seq, container_T, dz_of_t):
    """Copy of T_seq (T, 4, 4) moved along the container's z axis by dz_of_t (T,) metres."""
    out = T_seq.copy()
    out[:, :3, 3] += dz_of_t[:, None] * container_T[:3, 2][None]
    return out


def _food(scene):
    return scene.instances["food"]


def test_food_that_never_leaves_the_wok_is_not_a_toss(wok_scene):
    poses, t = _static_history(wok_scene)
    result = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))
    toss, held = result["conditions"]
    assert toss["kind"] == "left_and_returned" and toss["satisfied"] is False and toss["value"] == 0.0
    assert held["satisfied"] is True  # the food is in the wok
    assert result["success"] is False
    assert all(not v["left"] and v["back"] for v in toss["per_object"].values())


def test_food_that_leaves_and_lands_back_in_the_wok_is_a_toss(wok_scene):
    poses, t = _static_history(wok_scene)
    T_wok = poses["wok"][0]
    rise = 0.10 * np.clip(np.sin(np.pi * (t - 0.05) / 0.3), 0.0, None) * (t < 0.35)  # up 10 cm and back
    for n in _food(wok_scene):
        poses[n] = _lift(poses[n], T_wok, rise)
    result = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))
    toss = result["conditions"][0]
    assert toss["satisfied"] is True and toss["value"] == 1.0
    assert all(v["away_s"] >= 0.05 and v["back"] for v in toss["per_object"].values())
    assert result["success"] is True


def test_food_that_leaves_and_lands_outside_the_wok_is_not_a_toss(wok_scene):
    poses, t = _static_history(wok_scene)
    T_wok = poses["wok"][0]
    rise = 0.10 * (t > 0.05)  # up 10 cm and still there ...
    for n in _food(wok_scene):
        p = _lift(poses[n], T_wok, rise)
        p[-1, :3, 3] = T_wok[:3, 3] + np.array([0.0, 0.0, -0.02]) + 0.4 * T_wok[:3, 1]  # ... lands 40 cm aside
        poses[n] = p
    toss = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))["conditions"][0]
    assert toss["satisfied"] is False
    assert all(v["left"] and not v["back"] for v in toss["per_object"].values())


def test_a_toss_needs_the_stated_time_above_the_rim_and_half_of_the_food(wok_scene):
    poses, t = _static_history(wok_scene)
    T_wok = poses["wok"][0]
    blip = 0.10 * (np.abs(t - 0.2) < 0.015)  # 3 samples above the rim: 0.02 s < 0.05 s
    food = _food(wok_scene)
    for n in food:
        poses[n] = _lift(poses[n], T_wok, blip)
    toss = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))["conditions"][0]
    assert toss["satisfied"] is False and all(not v["left"] for v in toss["per_object"].values())
    poses, t = _static_history(wok_scene)
    up = 0.10 * ((t > 0.05) & (t < 0.3))
    k = int(np.ceil(0.5 * len(food)))
    for n in food[:k]:  # half (rounded up) of the pieces flip: enough
        poses[n] = _lift(poses[n], T_wok, up)
    toss = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))["conditions"][0]
    assert toss["satisfied"] is True and toss["value"] == pytest.approx(k / len(food))
    for n in food[: k - 1]:
        poses[n] = np.repeat(poses[n][:1], len(t), axis=0)
    toss = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))["conditions"][0]
    assert toss["satisfied"] is (1 / len(food) >= 0.5)


def test_food_carried_by_a_moving_wok_has_not_left_it(wok_scene):
    """The rim is measured in the wok's own frame: lifting and tilting the wok with the food in it is no toss."""
    poses, t = _static_history(wok_scene)
    a = np.radians(30.0) * np.sin(np.pi * t / t[-1])
    for k in range(len(t)):
        M = np.eye(4)
        M[:3, :3] = np.array([[np.cos(a[k]), 0, np.sin(a[k])], [0, 1, 0], [-np.sin(a[k]), 0, np.cos(a[k])]])
        M[2, 3] = 0.3 * np.sin(np.pi * t[k] / t[-1])
        pivot = poses["wok"][0][:3, 3]
        S = np.eye(4)
        S[:3, 3] = -pivot
        U = np.eye(4)
        U[:3, 3] = pivot
        move = U @ M @ S
        for n in ["wok", *_food(wok_scene)]:
            poses[n][k] = move @ poses[n][0]
    toss = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))["conditions"][0]
    assert toss["satisfied"] is False and max(v["max_rise_m"] for v in toss["per_object"].values()) < 0.0


def test_a_history_condition_without_a_history_is_not_met_and_says_why(wok_scene):
    result = evaluate_success(wok_scene.scenario.spec, wok_scene.world, None)
    toss = result["conditions"][0]
    assert toss["satisfied"] is False and "pose history" in toss["reason"]
    assert result["success"] is False
    assert [c["summary"] for c in result["conditions"]] == [condition_summary(c) for c in wok_scene.scenario.spec.success]


def test_instances_are_read_from_the_world_object_names(wok_scene):
    inst = instances_of(wok_scene.scenario.spec, wok_scene.world)
    assert inst["food"] == wok_scene.instances["food"] and inst["wok"] == ["wok"]
    assert inst["distractor"] == wok_scene.instances["distractor"]


def test_pose_history_validates_and_round_trips(tmp_path, wok_scene):
    rec = PoseRecorder(wok_scene.world, ("wok", "food_0"))
    for k in range(3):
        rec.sample(0.01 * k)
    h = rec.history()
    assert len(h) == 3 and h.objects == ("wok", "food_0") and h.poses("wok").shape == (3, 4, 4)
    back = PoseHistory.load_npz(h.save_npz(tmp_path / "poses.npz"))
    assert np.array_equal(back.t_s, h.t_s) and np.array_equal(back.poses("food_0"), h.poses("food_0"))
    with pytest.raises(SimError, match="strictly increasing"):
        PoseHistory(np.array([0.0, 0.0]), {})
    with pytest.raises(SimError, match=r"object 'x': poses must be \(2, 4, 4\)"):
        PoseHistory(np.array([0.0, 1.0]), {"x": np.zeros((3, 4, 4))})
    with pytest.raises(SimError, match="no object 'mug'"):
        h.poses("mug")
    with pytest.raises(SimError, match="not a pose history"):
        PoseHistory.load_npz(tmp_path / "missing.npz")


def test_condition_summaries_state_the_thresholds_evaluated():
    from zerodex.sim.scenarios import get_scenario

    (down,) = get_scenario("hammer").spec.success
    assert condition_summary(down) == "peg at least 1 cm lower than at the start"
    toss, _ = get_scenario("wok_toss").spec.success
    assert "50%" in condition_summary(toss) and "1 cm" in condition_summary(toss) and "0.05 s" in condition_summary(toss)
    (pour,) = get_scenario("pour_kettle").spec.success
    assert "35 deg" in condition_summary(pour)


def test_the_env_report_form_of_a_history_is_accepted(wok_scene):
    from zerodex.sim.ground_truth import evaluate_conditions

    poses, t = _static_history(wok_scene)
    up = 0.10 * ((t > 0.05) & (t < 0.3))
    for n in _food(wok_scene):
        poses[n] = _lift(poses[n], poses["wok"][0], up)
    doc = {"t_s": t, "rate_hz": 100.0, "objects": poses}
    assert evaluate_success(wok_scene.scenario.spec, wok_scene.world, doc)["success"] is True
    assert evaluate_conditions(wok_scene.world, wok_scene.scenario.spec, wok_scene.instances, pose_history=doc)["success"] is True
    with pytest.raises(SimError, match="needs 't_s' and 'objects'"):
        PoseHistory.from_dict({"t_s": t})


def test_moved_down_starts_from_the_history_or_from_where_the_scene_put_the_object():
    from zerodex.sim.scenarios import get_scenario

    scene = make_scene("hammer", 1, n_cameras=1, width=32, height=24, include_robot=False)
    spec = scene.scenario.spec
    assert evaluate_success(spec, scene.world)["conditions"][0]["value"] == pytest.approx(0.0, abs=1e-5)
    T0 = scene.world.T_world_obj("peg")
    higher = T0.copy()
    higher[2, 3] += 0.012  # a history that starts 1.2 cm higher: the peg went down 1.2 cm since
    doc = {"t_s": [0.0, 1.0], "objects": {"peg": [higher, T0]}}
    result = evaluate_success(spec, scene.world, doc)
    assert result["conditions"][0]["value"] == pytest.approx(0.012) and result["success"] is True
    assert get_scenario("hammer").spec.success[0].needs_history is False
    scene.close()


def test_a_region_condition_may_test_a_named_part_of_the_object_instead_of_its_box_centre(wok_scene):
    """The wok stands with its bowl on the burner; its long handle puts its bounding box's centre
    about 9 cm off the bowl's, outside the burner's support region: `point_part` judges the bowl."""
    from zerodex.sim.ground_truth import object_center_world
    from zerodex.sim.scenarios.spec import Condition

    world = wok_scene.world
    box = Condition(kind="in_region", objects=["wok"], region_of="stove", part="support")
    bowl = box.model_copy(update={"point_part": "opening"})
    spec = wok_scene.scenario.spec
    off = np.linalg.norm((object_center_world(world, "wok") - object_center_world(world, "wok", "opening"))[:2])
    assert off > 0.07
    assert evaluate_success(spec.model_copy(update={"success": [box]}), world)["success"] is False
    judged = evaluate_success(spec.model_copy(update={"success": [bowl]}), world)
    assert judged["success"] is True and "opening centre" in judged["conditions"][0]["summary"]
    with pytest.raises(ValueError, match="point_part is for in_region and fraction_in_region only"):
        Condition(kind="moved_down", objects=["peg"], point_part="top")


def test_food_dropped_into_the_wok_from_above_is_not_a_toss(wok_scene):
    """Food carried in from above rises over the rim and ends in the wok, but was never in it at
    the start: the put-in step of a long task must not count as its toss."""
    poses, t = _static_history(wok_scene)
    T_wok = poses["wok"][0]
    above = 0.12 * np.clip(1.0 - t / 0.3, 0.0, None)  # starts 12 cm up, lowered in over 0.3 s
    for n in _food(wok_scene):
        poses[n] = _lift(poses[n], T_wok, above)
    toss = evaluate_success(wok_scene.scenario.spec, wok_scene.world, PoseHistory(t, poses))["conditions"][0]
    assert toss["satisfied"] is False
    assert all(v["left"] and v["back"] and not v["started_in"] for v in toss["per_object"].values())
