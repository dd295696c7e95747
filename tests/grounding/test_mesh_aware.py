"""Mesh-aware keypoints: invariance to the object frame, accuracy against the free lift, the checks."""

import numpy as np
import pytest
import trimesh

from zerodex.geometry.rig import Rig
from zerodex.geometry.robust_lift import robust_lift
from zerodex.grounding.errors import GroundingError
from zerodex.grounding.mesh_aware import MeshAwareConfig, mesh_aware_point, mesh_aware_points, observations_from_answers
from zerodex.known_objects import KnownObject

from tests.grounding.helpers import ring_of_cameras

SIGMA_PX = 8.0


def _rig(n: int = 3) -> Rig:
    return Rig(tuple(ring_of_cameras(n)), ())


def _bar(centre_world: np.ndarray) -> trimesh.Trimesh:
    """A 2 x 2 x 14 cm bar lying along y, centred at `centre_world` (a handle whose centre is the target)."""
    bar = trimesh.creation.box((0.02, 0.14, 0.02))
    bar.apply_translation(centre_world)
    return bar


def _noisy_observations(rig: Rig, point_world: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {cam.name: cam.project(point_world[None, :]).uv_px[0] + rng.standard_normal(2) * SIGMA_PX for cam in rig}


def _random_T(rng: np.random.Generator) -> np.ndarray:
    q = rng.standard_normal(4)
    T = trimesh.transformations.quaternion_matrix(q / np.linalg.norm(q))
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


def test_output_does_not_depend_on_the_frame_the_mesh_is_expressed_in():
    rig = _rig()
    target = np.array([0.02, -0.01, 0.04])
    mesh_world = _bar(target)
    table = trimesh.creation.box((0.8, 0.8, 0.04))
    table.apply_translation([0.0, 0.0, 0.01])
    rng = np.random.default_rng(3)
    applied = 0
    for draw in range(6):
        obs = _noisy_observations(rig, target, rng)
        free = robust_lift(rig, obs).point_world
        prior = ("solid", "surface")[draw % 2]
        cfg = MeshAwareConfig(prior=prior)
        base = mesh_aware_point(rig, obs, free, [KnownObject("bar", "thing", mesh_world, np.eye(4)), KnownObject("table", "table", table, np.eye(4), fixed=True)], cfg)
        applied += base.applied
        for _ in range(3):
            objects = []
            for name, mesh in (("bar", mesh_world), ("table", table)):
                T = _random_T(rng)
                mesh_obj = mesh.copy()
                mesh_obj.apply_transform(np.linalg.inv(T))
                objects.append(KnownObject(name, "thing", mesh_obj, T))
            moved = mesh_aware_point(rig, obs, free, objects, cfg)
            assert (moved.applied, moved.object_name, moved.reason[:8]) == (base.applied, base.object_name, base.reason[:8])
            assert np.linalg.norm(moved.best_point_world - base.best_point_world) < 1e-3, draw
    assert applied >= 3


def test_the_solid_prior_beats_the_free_lift_on_a_thin_part():
    rig = _rig()
    target = np.array([0.0, 0.03, 0.05])
    known = [KnownObject("bar", "thing", _bar(target), np.eye(4))]
    rng = np.random.default_rng(0)
    free_err, mesh_err = [], []
    for _ in range(25):
        obs = _noisy_observations(rig, target, rng)
        free = np.asarray(robust_lift(rig, obs).point_world)
        est = mesh_aware_point(rig, obs, free, known, MeshAwareConfig(prior="solid"))
        free_err.append(np.linalg.norm(free - target))
        mesh_err.append(np.linalg.norm(est.best_point_world - target))
    assert np.mean(mesh_err) < 0.7 * np.mean(free_err)


def test_both_priors_at_once_equal_one_call_per_prior():
    rig = _rig()
    target = np.array([0.0, 0.03, 0.05])
    known = [KnownObject("bar", "thing", _bar(target), np.eye(4))]
    obs = _noisy_observations(rig, target, np.random.default_rng(4))
    free = np.asarray(robust_lift(rig, obs).point_world)
    both = mesh_aware_points(rig, obs, free, known, MeshAwareConfig(), ("solid", "surface"))
    for prior in ("solid", "surface"):
        one = mesh_aware_point(rig, obs, free, known, MeshAwareConfig(prior=prior))
        assert (one.applied, one.reason) == (both[prior].applied, both[prior].reason)
        np.testing.assert_allclose(one.best_point_world, both[prior].best_point_world)
    # the surface prior keeps to the bar's skin, the solid prior may lie inside it
    assert both["solid"].applied and both["surface"].applied
    assert not np.allclose(both["solid"].best_point_world, both["surface"].best_point_world)


def test_a_free_point_away_from_every_object_is_kept():
    rig = _rig()
    target = np.array([0.0, 0.0, 0.05])
    far_bar = _bar(np.array([0.3, 0.3, 0.05]))
    obs = _noisy_observations(rig, target, np.random.default_rng(1))
    free = robust_lift(rig, obs).point_world
    est = mesh_aware_point(rig, obs, free, [KnownObject("bar", "thing", far_bar, np.eye(4))])
    assert not est.applied and "no known object" in est.reason
    assert np.array_equal(est.best_point_world, np.asarray(free))


def test_an_object_beside_the_rays_is_rejected_by_the_checks():
    rig = _rig()
    target = np.array([0.0, 0.0, 0.05])
    # a small cube 4.5 cm beside the point: near enough to be considered, too far to explain the views
    cube = trimesh.creation.box((0.01, 0.01, 0.01))
    cube.apply_translation(target + [0.045, 0.0, 0.0])
    obs = {cam.name: cam.project(target[None, :]).uv_px[0] for cam in rig}
    free = robust_lift(rig, obs).point_world
    est = mesh_aware_point(rig, obs, free, [KnownObject("cube", "thing", cube, np.eye(4))], MeshAwareConfig(max_free_distance_m=0.05))
    assert not est.applied
    assert est.reason.startswith("rejected") or "overlaps" in est.reason


def test_movable_only_leaves_the_static_scene_out():
    rig = _rig()
    target = np.array([0.0, 0.0, 0.012])  # just above a table top at z = 0.01
    table = trimesh.creation.box((0.8, 0.8, 0.04))
    table.apply_translation([0.0, 0.0, -0.01])
    cube = trimesh.creation.box((0.02, 0.02, 0.02))
    cube.apply_translation([0.0, 0.0, 0.045])  # a movable cube 2.3 cm above the point
    known = [KnownObject("table", "table", table, np.eye(4), fixed=True), KnownObject("cube", "thing", cube, np.eye(4))]
    obs = {cam.name: cam.project(target[None, :]).uv_px[0] for cam in rig}
    free = np.asarray(robust_lift(rig, obs).point_world)
    anything = mesh_aware_point(rig, obs, free, known)
    movable = mesh_aware_point(rig, obs, free, known, movable_only=True)
    assert anything.object_name == "table"
    assert movable.object_name in (None, "cube")
    only_table = mesh_aware_point(rig, obs, free, known[:1], movable_only=True)
    assert not only_table.applied and "no movable known object" in only_table.reason


def test_the_rule_gives_each_label_its_prior():
    cfg = MeshAwareConfig(labels=("GRASP", "WAYPOINT"), prior="solid", label_priors=(("GRASP", "surface"),), movable_labels=("GRASP",))
    assert (cfg.prior_of("GRASP"), cfg.prior_of("WAYPOINT")) == ("surface", "solid")
    assert cfg.movable_only("GRASP") and not cfg.movable_only("WAYPOINT")
    with pytest.raises(GroundingError, match="prior of GRASP"):
        MeshAwareConfig(label_priors=(("GRASP", "volume"),))  # type: ignore[arg-type]


def test_answers_convert_to_pixels_and_nulls_stay_null():
    rig = _rig()
    obs = observations_from_answers(rig, {"cam0": (500.0, 500.0), "cam1": None})
    assert obs["cam1"] is None
    np.testing.assert_allclose(obs["cam0"], rig["cam0"].yx_1000_to_pixels(np.array([[500.0, 500.0]]))[0])


def test_the_label_rule_and_bad_settings():
    cfg = MeshAwareConfig()
    assert cfg.applies_to("GRASP") and cfg.applies_to("WAYPOINT") and not cfg.applies_to("APPLY_ACTION")
    assert cfg.movable_only("GRASP") and not cfg.movable_only("WAYPOINT")
    with pytest.raises(GroundingError):
        MeshAwareConfig(prior="volume")  # type: ignore[arg-type]
    with pytest.raises(GroundingError):
        MeshAwareConfig(max_shift_m=float("nan"))
    with pytest.raises(GroundingError):
        MeshAwareConfig(grid=(2, 9, 9))


def test_a_grounder_keypoint_keeps_its_free_point_and_the_outcome():
    from zerodex.grounding.grounder import KeypointResult
    from zerodex.grounding.mesh_aware import apply_to_keypoint
    from zerodex.vlm.queries import PointTarget

    rig = _rig()
    target = np.array([0.0, 0.03, 0.05])
    obs = _noisy_observations(rig, target, np.random.default_rng(5))
    answers = {cam.name: tuple(float(x) for x in cam.pixels_to_yx_1000(obs[cam.name][None, :])[0]) for cam in rig}
    lift = robust_lift(rig, obs)
    known = [KnownObject("bar", "thing", _bar(target), np.eye(4))]
    for label, changed in (("GRASP", True), ("APPLY_ACTION", False)):
        kp = KeypointResult(PointTarget(name="p", step_index=0, label=label, description="d"), np.asarray(lift.point_world),
                            "triangulation", answers, lift, True)
        out = apply_to_keypoint(kp, rig, known, MeshAwareConfig())
        if changed:
            assert out.mesh_aware is not None and out.mesh_aware.applied
            np.testing.assert_array_equal(out.free_point_world, kp.point_world)
            assert not np.allclose(out.point_world, kp.point_world)
        else:
            assert out is kp


def test_ground_keypoint_applies_the_mesh_aware_estimate_as_ground_does_and_grounding_json_shows_it(tmp_path):
    import asyncio
    import json

    from tests.grounding.test_grounder import POINTS, OracleVLM, _capture, _known
    from tests.grounding.test_grounder import _rig as _ring5
    from zerodex.grounding.grounder import Grounder, GrounderConfig
    from zerodex.grounding.report import write_grounding_run

    rig = _ring5()
    cfg = GrounderConfig(affordance="off", refine=False, mesh_aware=True, mesh_aware_labels=("GRASP",))
    grounder = Grounder(OracleVLM(rig, POINTS), cfg)
    full = grounder.ground_sync(_capture(rig), _known())
    grasp = full.keypoint("GRASP")
    assert grasp.mesh_aware is not None and grasp.mesh_aware.object_name == "mug_0"
    assert full.keypoint("WAYPOINT").mesh_aware is None  # not in the label rule
    again = asyncio.run(grounder.ground_keypoint(_capture(rig), grasp.target, full.reference_view, known_objects=_known()))
    assert again.keypoint.mesh_aware is not None and again.keypoint.mesh_aware.reason == grasp.mesh_aware.reason
    np.testing.assert_allclose(again.keypoint.point_world, grasp.point_world, atol=1e-9)
    np.testing.assert_allclose(again.keypoint.free_point_world, grasp.free_point_world, atol=1e-9)
    # without known objects (or with mesh_aware off) the re-grounded point is the free one
    bare = asyncio.run(grounder.ground_keypoint(_capture(rig), grasp.target, full.reference_view))
    np.testing.assert_allclose(bare.keypoint.point_world, grasp.free_point_world, atol=1e-9)

    doc = json.loads(write_grounding_run(tmp_path, full, _capture(rig), _known()).read_text())
    kp = {k["label"]: k for k in doc["keypoints"]}
    assert kp["GRASP"]["mesh_aware"]["object"] == "mug_0"
    assert kp["GRASP"]["mesh_aware"]["used"] == grasp.mesh_aware.applied
    assert kp["GRASP"]["mesh_aware"]["reason"] == grasp.mesh_aware.reason
    np.testing.assert_allclose(kp["GRASP"]["free_point_world"], grasp.free_point_world)
    assert kp["WAYPOINT"]["mesh_aware"] is None
    assert kp["WAYPOINT"]["free_point_world"] == kp["WAYPOINT"]["point_world"]


def test_the_surface_prior_keeps_a_free_point_deep_inside_a_part():
    rig = _rig()
    box = trimesh.creation.box((0.08, 0.08, 0.08))  # a thick part whose centre is the target
    target = np.array([0.0, 0.0, 0.0])
    obs = {cam.name: cam.project(target[None, :]).uv_px[0] for cam in rig}
    free = np.asarray(robust_lift(rig, obs).point_world)
    known = [KnownObject("box", "thing", box, np.eye(4))]
    deep = mesh_aware_point(rig, obs, free, known, MeshAwareConfig(prior="surface"))
    assert not deep.applied and "inside 'box'" in deep.reason
    assert np.allclose(deep.best_point_world, free)
    assert mesh_aware_point(rig, obs, free, known, MeshAwareConfig(prior="solid")).applied  # the solid prior has no such limit
