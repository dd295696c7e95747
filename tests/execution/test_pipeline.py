"""The single-step pipeline's flow: stages in order, each recorded, a failure ends the episode with
its value kept, and a resumed run takes the recorded stages instead of redoing them."""

import pytest

from zerodex.execution import pipeline as pl
from zerodex.execution.errors import ExecutionError
from zerodex.execution.stage_store import StageStore
from zerodex.execution.stages import STAGES, StageFailure
from zerodex.grasp.errors import GraspError


@pytest.fixture
def fake_stages(monkeypatch):
    calls = []

    def stage(name, fail=None):
        def run(*args, **kwargs):
            calls.append(name)
            if fail == name:
                return pl._Outcome({"partial": name}, {"note": "x"}, StageFailure(name, "because", "it failed"))
            return {"value": name}, {"summary": name}
        return run

    def install(fail=None):
        monkeypatch.setattr(pl, "_capture", lambda env, root, folder="capture", level=False: stage("observation" if folder != "capture" else "capture", fail)())
        for name in ("ground", "trajectory", "grasps", "motion", "execute"):
            monkeypatch.setattr(pl, f"_{name}", stage({"ground": "grounding", "execute": "execution"}.get(name, name), fail))
        return calls

    return install


def test_every_stage_runs_in_order_and_is_recorded(tmp_path, fake_stages):
    calls = fake_stages()
    report = pl.run_single_step(object(), object(), tmp_path)
    assert calls == list(STAGES) and report.completed and report.failure is None
    assert StageStore(tmp_path).completed() == STAGES
    assert report.values["motion"] == {"value": "motion"}
    assert report.to_json()["stages_done"] == list(STAGES)


def test_a_failing_stage_ends_the_episode_and_keeps_what_it_made(tmp_path, fake_stages):
    calls = fake_stages(fail="motion")
    seen = []
    report = pl.run_single_step(object(), object(), tmp_path, progress=lambda s, st: seen.append((s, st)))
    assert calls == ["capture", "grounding", "trajectory", "grasps", "motion"]
    assert not report.completed and report.failure.code == "motion_infeasible:because"
    assert report.failed_value == {"partial": "motion"} and "motion" not in report.values
    assert ("motion", "failed") in seen
    store = StageStore(tmp_path)
    assert store.completed() == ("capture", "grounding", "trajectory", "grasps")
    assert (tmp_path / "stages" / "04_motion.failed.json").is_file()


def test_a_typed_error_inside_a_stage_fails_that_stage_instead_of_the_run(tmp_path, fake_stages, monkeypatch):
    from zerodex.grasp.errors import GraspError

    calls = fake_stages()

    def broken(*args, **kwargs):
        calls.append("grasps")
        raise GraspError("cylinder fit: need at least 6 region points, got 5")

    monkeypatch.setattr(pl, "_grasps", broken)
    report = pl.run_single_step(object(), object(), tmp_path)
    assert calls == ["capture", "grounding", "trajectory", "grasps"]
    assert report.failure.stage == "grasps" and report.failure.reason == "error" and report.failure.code == "no_grasp"
    assert "GraspError: cylinder fit" in report.failure.detail
    assert (tmp_path / "stages" / "03_grasps.failed.json").is_file()


def test_resume_takes_recorded_stages_and_redoes_the_failed_one(tmp_path, fake_stages):
    fake_stages(fail="motion")
    pl.run_single_step(object(), object(), tmp_path)
    calls = fake_stages()
    calls.clear()
    report = pl.run_single_step(object(), object(), tmp_path, resume=True)
    assert calls == ["motion", "execution", "observation"]
    assert report.resumed == ("capture", "grounding", "trajectory", "grasps") and report.completed


def test_a_fresh_run_forgets_earlier_records(tmp_path, fake_stages):
    fake_stages()
    pl.run_single_step(object(), object(), tmp_path)
    calls = fake_stages(fail="capture")
    calls.clear()
    report = pl.run_single_step(object(), object(), tmp_path)
    assert calls == ["capture"] and report.failure.stage == "capture"
    assert StageStore(tmp_path).completed() == ()


def test_resume_after_execution_without_observation_is_refused(tmp_path, fake_stages):
    fake_stages(fail="observation")
    pl.run_single_step(object(), object(), tmp_path)
    with pytest.raises(ExecutionError, match="cannot be resumed"):
        pl.run_single_step(object(), object(), tmp_path, resume=True)


def test_the_exact_depth_baseline_sees_the_stereo_left_camera_with_its_own_depth():
    import numpy as np

    from zerodex.capture import Capture
    from zerodex.sim.cameras import default_rig

    rig = default_rig(n_cameras=3, width=32, height=24)
    left = rig.stereo_pairs[0].left
    images = {c.name: np.zeros((24, 32, 3), np.uint8) for c in rig}
    depth = {c.name: np.full((24, 32), 1.0 + i, np.float32) for i, c in enumerate(rig)}
    one = pl.exact_depth_baseline_capture(Capture(rig, images, depth, source="cap"))
    assert one.camera_names == (left,) and np.array_equal(one.depth[left], depth[left])
    with pytest.raises(ExecutionError, match="needs a depth image of 'front_left'"):
        pl.exact_depth_baseline_capture(Capture(rig, images, {}, source="cap"))
    single = default_rig(n_cameras=1, width=32, height=24)
    with pytest.raises(ExecutionError, match="no pair"):
        pl.exact_depth_baseline_capture(Capture(single, {c.name: images[c.name] for c in single}, source="cap"))
    assert pl.PipelineSettings(grounding_method="rgbd_exact").grounding_method == "rgbd_exact"


def test_settings_are_checked():
    with pytest.raises(ExecutionError, match="grasp_method"):
        pl.PipelineSettings(grasp_method="magic")
    with pytest.raises(ExecutionError, match="grounding_method"):
        pl.PipelineSettings(grounding_method="lidar")
    for bad in (0.5, 2.5, float("nan")):
        with pytest.raises(ExecutionError, match="power_hold_scale"):
            pl.PipelineSettings(power_hold_scale=bad)


# ------------------------------------------------------------------ the region fallback, on a small case
def _pot_case():
    """A two-handled pot (tests/execution/test_grasp_input.py's) with the vote on its +x handle, an
    env that gives the base and the arm's state, and top-down grasps at a given palm origin."""
    from types import SimpleNamespace

    import numpy as np

    from tests.execution.test_grasp_input import _grasp, _two_handled_pot

    pot = _two_handled_pot()
    on_handle = pot.mesh_obj.vertices[pot.mesh_obj.vertices[:, 0] > 0.1]
    region = SimpleNamespace(points_world=on_handle + pot.T_world_obj[:3, 3])
    grounding = SimpleNamespace(affordance=SimpleNamespace(region=region, object_name="pot"),
                                keypoint=lambda label: None, manipulated_object="pot")
    T_base = np.eye(4)
    T_base[:3, 3] = [-0.45, 0.0, 0.75]
    env = SimpleNamespace(T_world_base=lambda: T_base, robot_state=lambda: SimpleNamespace(q_arm_rad=np.zeros(7)))
    traj = SimpleNamespace(T_world_obj=pot.T_world_obj[None], dt_s=0.05, binding_range=None, release_at_end=True)

    def grasp_at(x):
        g = _grasp(1.0)
        g.T_obj_palm[:3, 3] = [x, 0.0, 0.08]
        object.__setattr__(g, "object_name", "pot")
        return g

    return pot, grounding, env, traj, grasp_at


def _fake_generation(made, by_region):
    from zerodex.grasp.generate import GenerationResult

    def generate(problem, prior, settings):
        made.append(problem.region_source)
        grasps = tuple(g for g in by_region.get(problem.region_source, ()) if prior.allows(g.T_obj_palm))
        return GenerationResult(grasps, "template", len(grasps), 0.0, 0.0, None)
    return generate


def test_the_grasp_stage_falls_back_to_the_like_parts_when_the_grounded_region_is_out_of_reach(monkeypatch):
    pot, grounding, env, traj, grasp_at = _pot_case()
    far, near = grasp_at(0.11), grasp_at(-0.11)  # the +x handle: the wrist 0.70 m from the shoulder, beyond its reach
    made: list[str] = []
    monkeypatch.setattr(pl, "_generate", _fake_generation(made, {"affordance_region": [far], "similar_parts": [near]}))
    value, summary = pl._grasps(env, grounding, (None, (pot,)), traj, pl.PipelineSettings())
    assert made == ["affordance_region", "similar_parts"]
    assert value.region_source == "similar_parts" and value.grasps == (near,)
    assert value.regions_tried == (("affordance_region", 0, 0),)
    assert summary["region"] == "similar_parts" and [r["region"] for r in summary["regions_tried"]] == made
    # nothing anywhere: the stage fails after the whole object, and says so
    made.clear()
    monkeypatch.setattr(pl, "_generate", _fake_generation(made, {}))
    outcome = pl._grasps(env, grounding, (None, (pot,)), traj, pl.PipelineSettings())
    assert made == ["affordance_region", "similar_parts", "top", "whole_object"]
    assert outcome.failure.reason == "no_grasp" and "whole_object" in outcome.failure.detail


def test_a_region_the_generators_refuse_is_a_region_without_grasps_not_a_crash(monkeypatch):
    from zerodex.grasp.errors import GraspError

    pot, grounding, env, traj, grasp_at = _pot_case()
    made: list[str] = []
    fallback = _fake_generation(made, {"similar_parts": [grasp_at(-0.11)]})

    def generate(problem, prior, settings):
        if problem.region_source == "affordance_region":
            made.append(problem.region_source)
            raise GraspError("cylinder fit: need at least 6 region points, got 5")
        return fallback(problem, prior, settings)

    monkeypatch.setattr(pl, "_generate", generate)
    value, summary = pl._grasps(env, grounding, (None, (pot,)), traj, pl.PipelineSettings())
    assert made == ["affordance_region", "similar_parts"] and value.region_source == "similar_parts"
    assert summary["errors"] == ["affordance_region: cylinder fit: need at least 6 region points, got 5"]
    monkeypatch.setattr(pl, "_generate", lambda problem, prior, settings: (_ for _ in ()).throw(GraspError("bad region")))
    outcome = pl._grasps(env, grounding, (None, (pot,)), traj, pl.PipelineSettings())
    assert outcome.failure.reason == "no_grasp" and "bad region" in outcome.failure.detail


def test_the_motion_stage_widens_the_region_when_no_grasp_of_it_is_feasible_for_the_arm(monkeypatch):
    from types import SimpleNamespace

    import zerodex.motion as motion
    from zerodex.grasp.generate import GenerationResult

    pot, grounding, env, traj, grasp_at = _pot_case()
    colliding, whole = grasp_at(-0.11), grasp_at(0.0)
    made: list[str] = []
    monkeypatch.setattr(pl, "_generate", _fake_generation(made, {"similar_parts": [grasp_at(-0.1)], "whole_object": [whole]}))
    monkeypatch.setattr(motion, "build_planning_model", lambda known, T_base, **kw: None)

    def select(cands, *args, **kwargs):  # only the whole object's grasp is feasible
        ok = [c for c in cands if c.label.endswith("@whole_object")]
        why = SimpleNamespace(to_json=lambda: {"reason": "collision:link5/pot", "segment": "carry", "waypoint": 0})
        rejected = tuple((c, why) for c in cands if c not in ok)
        return SimpleNamespace(feasible=bool(ok), grasp=ok[0] if ok else None, rejected=rejected, plan=None,
                               out_of_time=False)

    monkeypatch.setattr(motion, "select_grasp", select)
    values = {"capture": (None, (pot,)), "grounding": grounding, "trajectory": traj,
              "grasps": pl.RegionGeneration((colliding,), "template", 1, 0.0, 0.0, None)}
    choice, summary = pl._motion(env, values, pl.PipelineSettings(num_validate=0))
    assert made == ["similar_parts", "top", "whole_object"]
    assert choice.grasp is whole and summary["grasp"] == "pot/template/0@whole_object" and summary["region"] == "whole_object"
    assert [r["region"] for r in summary["regions"]] == ["affordance_region", "similar_parts", "top", "whole_object"]
    assert [r["reason"] for r in summary["rejected"]] == ["collision:link5/pot"] * 2
    # a grasp stage that ended on the like parts already: motion goes on with the whole object alone
    made.clear()
    values["grasps"] = pl.RegionGeneration((colliding,), "template", 1, 0.0, 0.0, None, region_source="similar_parts",
                                           regions_tried=(("affordance_region", 0, 0),))
    choice, summary = pl._motion(env, values, pl.PipelineSettings(num_validate=0))
    assert made == ["top", "whole_object"] and choice.grasp is whole


def test_the_motion_stage_spends_at_most_its_per_region_share_of_validations_before_widening(monkeypatch):
    from types import SimpleNamespace

    import zerodex.execution.grasp_input as gi
    import zerodex.grasp as grasp
    import zerodex.motion as motion

    pot, grounding, env, traj, grasp_at = _pot_case()
    made: list[str] = []
    other = grasp_at(-0.1)
    monkeypatch.setattr(pl, "_generate", _fake_generation(made, {"similar_parts": [other]}))
    monkeypatch.setattr(motion, "build_planning_model", lambda known, T_base, **kw: None)
    monkeypatch.setattr(gi, "grasp_scene", lambda problem: None)

    def select(cands, *args, **kwargs):  # every grasp is feasible for the arm
        return SimpleNamespace(feasible=True, grasp=cands[0], rejected=(), plan=None, out_of_time=False)

    def validate(scene, T_obj_palm, q_grasp, q_squeeze):  # only the other handle's grasp holds
        ok = T_obj_palm is other.T_obj_palm
        return SimpleNamespace(passed=ok, reason=None if ok else "squeeze: moved 4.0 cm, turned 20.0 deg",
                               failed_axis=None, wall_s=0.0)

    monkeypatch.setattr(motion, "select_grasp", select)
    monkeypatch.setattr(grasp, "validate_grasp", validate)
    monkeypatch.setattr(type(other), "with_validation", lambda self, v: self)
    values = {"capture": (None, (pot,)), "grounding": grounding, "trajectory": traj,
              "grasps": pl.RegionGeneration(tuple(grasp_at(-0.11) for _ in range(4)), "template", 4, 0.0, 0.0, None)}
    choice, summary = pl._motion(env, values, pl.PipelineSettings(num_validate=5, num_validate_per_region=2))
    assert [v["grasp"] for v in summary["validations"]] == ["pot/template/0", "pot/template/1",
                                                            "pot/template/0@similar_parts"]
    assert choice.grasp is other and summary["region"] == "similar_parts" and made == ["similar_parts"]
    with pytest.raises(ExecutionError, match="num_validate_per_region"):
        pl.PipelineSettings(num_validate_per_region=0)


def test_the_motion_stage_stops_when_its_time_budget_is_spent(monkeypatch):
    import time
    from types import SimpleNamespace

    import zerodex.motion as motion

    pot, grounding, env, traj, grasp_at = _pot_case()
    made: list[str] = []
    monkeypatch.setattr(pl, "_generate", _fake_generation(made, {"similar_parts": [grasp_at(-0.1)], "whole_object": [grasp_at(0.0)]}))
    monkeypatch.setattr(motion, "build_planning_model", lambda known, T_base, **kw: None)
    budgets: list[float] = []

    def slow_select(cands, *args, time_budget_s=None, **kwargs):  # every grasp fails, slowly
        budgets.append(time_budget_s)
        time.sleep(0.2)
        why = SimpleNamespace(to_json=lambda: {"reason": "too_fast", "segment": "skill", "waypoint": 40})
        return SimpleNamespace(feasible=False, grasp=None, rejected=((cands[0], why),), plan=None, out_of_time=True)

    monkeypatch.setattr(motion, "select_grasp", slow_select)
    values = {"capture": (None, (pot,)), "grounding": grounding, "trajectory": traj,
              "grasps": pl.RegionGeneration((grasp_at(-0.11),), "template", 1, 0.0, 0.0, None)}
    outcome = pl._motion(env, values, pl.PipelineSettings(num_validate=0, motion_budget_s=0.1))
    # selection got what was left of the budget, ran out, and the wider regions were never generated
    assert len(budgets) == 1 and 0 < budgets[0] <= 0.1 and made == []
    assert outcome.failure.reason == "too_fast" and "budget ran out" in outcome.failure.detail
    assert outcome.summary["out_of_time"] is True and outcome.summary["motion_budget_s"] == 0.1
    with pytest.raises(ExecutionError, match="motion_budget_s"):
        pl.PipelineSettings(motion_budget_s=0.0)


def _stubbed_motion_stage(monkeypatch):
    """`_pot_case` with the motion stage's generation, planning model and grasp scene stubbed, and
    four grasps at the same palm pose (told apart by identity)."""
    import zerodex.execution.grasp_input as gi
    import zerodex.motion as motion

    pot, grounding, env, traj, grasp_at = _pot_case()
    monkeypatch.setattr(pl, "_generate", _fake_generation([], {}))
    monkeypatch.setattr(motion, "build_planning_model", lambda known, T_base, **kw: None)
    monkeypatch.setattr(gi, "grasp_scene", lambda problem: None)
    return pot, grounding, env, traj, tuple(grasp_at(-0.11) for _ in range(4))


def test_the_motion_stage_validates_first_and_plans_motion_only_for_grasps_that_pass(monkeypatch):
    from types import SimpleNamespace

    import zerodex.grasp as grasp
    import zerodex.motion as motion

    pot, grounding, env, traj, grasps = _stubbed_motion_stage(monkeypatch)
    holding = {id(grasps[1].T_obj_palm), id(grasps[2].T_obj_palm)}
    planned: list[list[str]] = []

    def select(cands, *args, **kwargs):  # the arm can take the third grasp, not the second
        planned.append([c.label for c in cands])
        ok = cands[0].label == "pot/template/2"
        why = SimpleNamespace(to_json=lambda: {"reason": "collision:link5/pot", "segment": "carry", "waypoint": 0})
        return SimpleNamespace(feasible=ok, grasp=cands[0] if ok else None, rejected=() if ok else ((cands[0], why),),
                               plan=None, out_of_time=False)

    def validate(scene, T_obj_palm, q_grasp, q_squeeze):
        ok = id(T_obj_palm) in holding
        return SimpleNamespace(passed=ok, reason=None if ok else "axis +fx: moved 6.0 cm", failed_axis=None, wall_s=0.0)

    monkeypatch.setattr(motion, "select_grasp", select)
    monkeypatch.setattr(grasp, "validate_grasp", validate)
    monkeypatch.setattr(type(grasps[0]), "with_validation", lambda self, v: self)
    values = {"capture": (None, (pot,)), "grounding": grounding, "trajectory": traj,
              "grasps": pl.RegionGeneration(grasps, "template", 4, 0.0, 0.0, None)}
    choice, summary = pl._motion(env, values, pl.PipelineSettings())
    assert planned == [["pot/template/1"], ["pot/template/2"]]  # never for the first, which failed validation
    assert choice.grasp is grasps[2] and summary["grasp"] == "pot/template/2"
    assert [v["grasp"] for v in summary["validations"]] == ["pot/template/0", "pot/template/1", "pot/template/2"]
    assert [r["reason"].split(":")[0] for r in summary["rejected"]] == ["validation", "collision"]

    # none holds: no motion is planned, and the stage says the validation is what failed
    holding.clear()
    planned.clear()
    outcome = pl._motion(env, values, pl.PipelineSettings())
    assert planned == [] and outcome.failure.reason == "no_grasp"
    assert "none of the" in outcome.failure.detail and "six-axis validation" in outcome.failure.detail


def test_when_no_grasp_passes_the_six_axes_those_failing_under_a_load_get_the_carry_check(monkeypatch):
    from types import SimpleNamespace

    import zerodex.grasp as grasp
    import zerodex.grasp.carry as carry
    import zerodex.motion as motion

    pot, grounding, env, traj, grasps = _stubbed_motion_stage(monkeypatch)
    # the first fails the touch check (no load), the others under a load: the second at the first
    # axis (+fx), the third and fourth at the third (+fy); the third and fourth carry
    axis = {id(g.T_obj_palm): (None, "+fx", "+fy", "+fy")[i] for i, g in enumerate(grasps)}
    held_axes = {None: 0, "+fx": 1, "+fy": 3}
    carries = {id(grasps[2].T_obj_palm), id(grasps[3].T_obj_palm)}
    planned: list[list[str]] = []
    carried: list[int] = []

    def select(cands, *args, **kwargs):
        planned.append([c.label for c in cands])
        return SimpleNamespace(feasible=True, grasp=cands[0], rejected=(), plan=None, out_of_time=False)

    def validate(scene, T_obj_palm, q_grasp, q_squeeze):
        a = axis[id(T_obj_palm)]
        return SimpleNamespace(passed=False, reason="touch: thumb" if a is None else f"axis {a}: moved 9.0 cm",
                               failed_axis=a, wall_s=0.0, axes=tuple(range(held_axes[a])))

    def validate_carry(scene, T_obj_palm, q_grasp, q_squeeze, T_world_obj, dt_s):
        assert T_world_obj is traj.T_world_obj and dt_s == traj.dt_s
        carried.append(id(T_obj_palm))
        ok = id(T_obj_palm) in carries
        return SimpleNamespace(passed=ok, reason=None if ok else "carry: moved 6.0 cm at waypoint 3 of 9",
                               failed_axis=None if ok else "carry", wall_s=0.0)

    monkeypatch.setattr(motion, "select_grasp", select)
    monkeypatch.setattr(grasp, "validate_grasp", validate)
    monkeypatch.setattr(carry, "validate_carry", validate_carry)
    monkeypatch.setattr(type(grasps[0]), "with_validation", lambda self, v: self)
    values = {"capture": (None, (pot,)), "grounding": grounding, "trajectory": traj,
              "grasps": pl.RegionGeneration(grasps, "template", 4, 0.0, 0.0, None)}
    choice, summary = pl._motion(env, values, pl.PipelineSettings())
    # the touch failure is never carried; those that held under more loads go first: the third holds
    assert carried == [id(grasps[2].T_obj_palm)]
    assert planned == [["pot/template/2"]] and choice.grasp is grasps[2]
    assert [(v["grasp"], v["check"]) for v in summary["validations"]][-1:] == [("pot/template/2", "carry")]
    assert summary["carry_validations"] == 1

    # without the fallback the stage fails as before, naming the six-axis validation
    carried.clear()
    outcome = pl._motion(env, values, pl.PipelineSettings(num_carry_validate=0))
    assert carried == [] and outcome.failure.reason == "no_grasp" and "six-axis" in outcome.failure.detail
    # with it and nothing carrying, the detail says both checks failed
    carries.clear()
    carried.clear()
    outcome = pl._motion(env, values, pl.PipelineSettings())
    assert carried == [id(grasps[i].T_obj_palm) for i in (2, 3, 1)] and "carry validation" in outcome.failure.detail

    # a trajectory the check refuses ends the fallback with a typed failure, not an exception
    def refuse(*args, **kwargs):
        raise GraspError("carry validation: the trajectory lasts 90.0 s, more than max_duration_s 60.0 s")

    monkeypatch.setattr(carry, "validate_carry", refuse)
    outcome = pl._motion(env, values, pl.PipelineSettings())
    assert outcome.failure.reason == "no_grasp"
    assert outcome.summary["rejected"][-1]["reason"] == "validation:carry refused"
    with pytest.raises(ExecutionError, match="num_carry_validate"):
        pl.PipelineSettings(num_carry_validate=-1)


def test_the_votes_dense_samples_are_a_wider_region_only_when_the_grasps_took_its_vertices():
    from dataclasses import replace
    from types import SimpleNamespace

    import numpy as np

    from zerodex.execution.grasp_input import grasp_problem

    obj, grounding, _, _, _ = _pot_case()
    primary = grasp_problem(grounding, obj, 0, dense=False)
    # a vote without surface samples: the dense problem would be the same vertices
    assert pl._dense_problem(grounding, obj, primary, pl.PipelineSettings()) is None
    on = grounding.affordance.region.points_world
    rng = np.random.default_rng(0)
    samples = on + rng.normal(0.0, 1e-3, on.shape)
    normals = np.tile([1.0, 0.0, 0.0], (len(on), 1))
    region = SimpleNamespace(points_world=on, samples_world=samples, sample_normals_world=normals)
    voted = SimpleNamespace(affordance=SimpleNamespace(region=region, object_name="pot"),
                            keypoint=lambda label: None, manipulated_object="pot")
    primary = grasp_problem(voted, obj, 0, dense=False)
    dense = pl._dense_problem(voted, obj, primary, pl.PipelineSettings())
    assert dense is not None and dense.region_source == "affordance_dense"
    assert np.allclose(dense.region_points_obj, samples - obj.T_world_obj[:3, 3])
    # the grasp stage took the samples already, or the region was not the vote's: nothing to add
    assert pl._dense_problem(voted, obj, primary, pl.PipelineSettings(region_points="dense")) is None
    assert pl._dense_problem(voted, obj, replace(primary, region_source="whole_object"), pl.PipelineSettings()) is None


# ------------------------------------------------------------------ a flat object: slide, then pinch
def _slide_result(done):
    from zerodex.execution.slide import SlideResult

    return SlideResult("trash", (), done, 0.027 if done else -0.05, -0.45)


@pytest.fixture
def flat_object(monkeypatch, fake_stages):
    """The first attempt finds no grasp of a flat object; the slide (faked) and the retry's stages
    (the fakes, the edge pinch succeeding) are recorded."""
    import zerodex.execution.slide as slide_mod

    calls = fake_stages()
    slides = []

    def grasps(env, grounding, captured, traj, settings):
        calls.append(f"grasps:{settings.grasp_method}")
        if settings.grasp_method != "edge_pinch":
            return StageFailure("grasps", "no_grasp", "no grasp candidate the arm can take")
        return {"value": "pinch"}, {"summary": "pinch"}

    def install(done=True):
        monkeypatch.setattr(pl, "_grasps", grasps)
        monkeypatch.setattr(pl, "_flat_object_without_grasp", lambda report, settings: _Wrapper()
                            if report.failure is not None and settings.grasp_method != "edge_pinch" else None)
        monkeypatch.setattr(slide_mod, "slide_to_edge",
                            lambda env, name, **kw: slides.append((name, kw)) or _slide_result(done))
        return calls, slides

    return install


class _Wrapper:
    name = "trash"


class _Env:
    """The arm's base at x = -0.4 m, as in the simulated scenes."""

    @staticmethod
    def T_world_base():
        import numpy as np

        T = np.eye(4)
        T[0, 3] = -0.4
        return T


def test_a_flat_object_without_a_grasp_is_slid_to_the_edge_and_the_subtask_run_again(tmp_path, flat_object):
    calls, slides = flat_object(done=True)
    seen = []
    report = pl.run_single_step(_Env(), object(), tmp_path, progress=lambda s, st: seen.append((s, st)))
    # the first attempt, the slide with the drags ending nearest the arm, then the retry from a new
    # capture with the first grounding kept (not asked again) and the edge pinch
    assert calls == ["capture", "grounding", "trajectory", "grasps:auto",
                     "capture", "trajectory", "grasps:edge_pinch", "motion", "execution", "observation"]
    assert slides and slides[0][1]["near_arm"] is True
    assert report.completed and report.preparation["first_failure"]["code"] == "no_grasp"
    assert report.preparation["slide"]["done"] and report.preparation["run_dir"] == pl.EDGE_PINCH_DIR
    assert ("slide to the edge", "done") in seen and "slide" in report.wall_s
    retry = StageStore(tmp_path / pl.EDGE_PINCH_DIR)
    assert retry.completed() == STAGES and retry.summary("grounding")["given"] is True
    assert (tmp_path / pl.EDGE_PINCH_DIR / pl.SLIDE_FILE).is_file()
    assert report.to_json()["preparation"]["slide"]["past_edge_m"] == pytest.approx(0.027)


def test_a_slide_that_does_not_reach_the_edge_keeps_the_first_failure_and_says_so(tmp_path, flat_object):
    calls, _ = flat_object(done=False)
    report = pl.run_single_step(_Env(), object(), tmp_path)
    assert calls == ["capture", "grounding", "trajectory", "grasps:auto"]
    assert report.failure.code == "no_grasp" and "not there" in report.failure.detail
    assert report.preparation["slide"]["done"] is False and not (tmp_path / pl.EDGE_PINCH_DIR / "stages").exists()


def test_a_run_whose_object_was_slid_resumes_only_a_finished_retry(tmp_path, flat_object):
    flat_object(done=True)
    pl.run_single_step(_Env(), object(), tmp_path)
    again = pl.run_single_step(_Env(), object(), tmp_path, resume=True)
    assert again.completed and again.resumed == STAGES and again.preparation["slide"]["done"]
    StageStore(tmp_path / pl.EDGE_PINCH_DIR).clear_from("execution")
    with pytest.raises(ExecutionError, match="slid to the table's edge"):
        pl.run_single_step(_Env(), object(), tmp_path, resume=True)


def test_sliding_is_a_setting_and_only_flat_objects_on_the_table_are_slid():
    import numpy as np
    import trimesh

    from zerodex.known_objects import KnownObject

    def at(name, mesh, z, fixed=False):
        T = np.eye(4)
        T[2, 3] = z
        return KnownObject(name, name, mesh, T, fixed=fixed)

    table = at("table", trimesh.creation.box((1.0, 1.0, 0.04)), 0.73, fixed=True)
    wrapper = at("trash", trimesh.creation.box((0.1, 0.13, 0.006)), 0.753)
    can = at("can", trimesh.creation.cylinder(radius=0.03, height=0.1), 0.80)

    class G:
        def __init__(self, name):
            self.manipulated_object = name

    def report(name, code="no_grasp", stage="grasps"):
        values = {"capture": (None, (table, wrapper, can)), "grounding": G(name), "trajectory": object()}
        return pl.EpisodeReport(None, values, StageFailure(stage, code, "x"), ())

    flat = pl._flat_object_without_grasp
    assert flat(report("trash"), pl.PipelineSettings()) is wrapper
    assert flat(report("trash", stage="motion"), pl.PipelineSettings()) is wrapper
    assert flat(report("can"), pl.PipelineSettings()) is None  # 10 cm tall
    assert flat(report("trash", code="collision", stage="motion"), pl.PipelineSettings()) is None
    assert flat(report("trash"), pl.PipelineSettings(slide_flat_objects=False)) is None
    assert flat(report("trash"), pl.PipelineSettings(grasp_method="edge_pinch")) is None


@pytest.mark.parametrize("recover_on", [True, False])
def test_an_execution_that_stops_part_way_backs_the_robot_out_home(tmp_path, monkeypatch, recover_on):
    from types import SimpleNamespace

    import numpy as np

    import zerodex.execution.recovery as recovery
    from zerodex.env import ExecutionReport, RobotState

    state = RobotState(np.zeros(7), np.zeros(6), np.zeros(6))
    stopped = ExecutionReport(False, "grasp_lost", "carry", 1.2, "the hand closed on nothing", 0.01, state, False, False, 1.5, 0.1)
    env = SimpleNamespace(execute=lambda trajectory: stopped)
    choice = SimpleNamespace(plan=SimpleNamespace(object_name="mug", to_json=dict, robot_trajectory=lambda: None))
    calls = []

    def fake_recover(env_, near, seed=0):
        calls.append(near)
        return recovery.Recovery(True, "home", 0.5)

    monkeypatch.setattr(recovery, "recover", fake_recover)
    out = pl._execute(env, choice, tmp_path, pl.PipelineSettings(recover_after_failure=recover_on))
    assert out.failure.stage == "execution" and out.failure.code == "execution:grasp_lost"
    if recover_on:
        assert calls == ["mug"] and out.summary["recovery"] == {"done": True, "detail": "home", "wall_s": 0.5}
        assert out.failure.detail == "the hand closed on nothing; then back home"
    else:
        assert calls == [] and "recovery" not in out.summary and out.failure.detail == "the hand closed on nothing"


def test_a_stop_on_purpose_is_not_followed_by_a_move(tmp_path, monkeypatch):
    from types import SimpleNamespace

    import numpy as np

    import zerodex.execution.recovery as recovery
    from zerodex.env import ExecutionReport, RobotState

    state = RobotState(np.zeros(7), np.zeros(6), np.zeros(6))
    stopped = ExecutionReport(False, "stopped", "carry", 1.2, "the operator pressed stop", 0.01, state, False, False, 1.5, 0.1)
    env = SimpleNamespace(execute=lambda trajectory: stopped)
    choice = SimpleNamespace(plan=SimpleNamespace(object_name="mug", to_json=dict, robot_trajectory=lambda: None))
    monkeypatch.setattr(recovery, "recover", lambda *a, **k: pytest.fail("no recovery after a stop"))
    out = pl._execute(env, choice, tmp_path, pl.PipelineSettings())
    assert out.failure.code == "execution:stopped" and "recovery" not in out.summary
