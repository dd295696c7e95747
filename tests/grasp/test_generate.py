"""generate_grasps: method dispatch, auto's choice by the cylinder fit, bad names."""

import numpy as np
import pytest
import trimesh

from tests.grasp.helpers import can_object, can_side_region
from zerodex.grasp.errors import GraspError
from zerodex.grasp.generate import METHODS, generate_grasps
from zerodex.grasp.scene import GraspObject, GraspScene


@pytest.fixture(scope="module")
def can():
    obj = can_object()
    p, n = can_side_region(obj)
    return GraspScene(obj), p, n


def test_bad_method_and_inputs_name_the_problem(can):
    scene, p, n = can
    with pytest.raises(GraspError, match="method must be one of template, optimize, auto"):
        generate_grasps(scene, p, n, method="sample")
    with pytest.raises(GraspError, match="num_validate"):
        generate_grasps(scene, p, n, num_validate=-1)
    with pytest.raises(GraspError, match="region normals"):
        generate_grasps(scene, p, n[:-1])
    assert METHODS == ("template", "optimize", "auto")


@pytest.mark.slow
def test_auto_takes_the_template_on_a_handle(can):
    scene, p, n = can
    r = generate_grasps(scene, p, n, method="auto", num_validate=0)
    assert r.fit is not None and r.fit.handle_like
    assert r.method_used == "template"
    assert r.candidates == len(r.grasps) > 0 and all(g.method == "template" for g in r.grasps)
    assert r.validate_s >= 0 and r.generate_s > 0


@pytest.mark.slow
def test_auto_starts_with_the_template_and_adds_the_optimizer_when_too_few_touch(monkeypatch):
    import zerodex.grasp.generate as generate

    obj = GraspObject.from_mesh("box", trimesh.creation.box((0.06, 0.06, 0.1)))
    p, n = obj.surface_points(3000, seed=1)
    keep = n[:, 0] > 0.9  # one flat face: no cylinder
    scene = GraspScene(obj)
    r = generate_grasps(scene, p[keep], n[keep], method="auto", num_validate=0)
    assert not r.fit.handle_like
    gated = sum(g.energies["gate"] > 0 for g in r.grasps if g.method == "template")
    assert r.method_used == ("template" if gated >= generate.AUTO_ENOUGH else "template+optimize")
    # a bar no template can meet: the optimizer runs too, and the merged list is best first
    monkeypatch.setattr(generate, "AUTO_ENOUGH", 10_000)
    both = generate_grasps(scene, p[keep], n[keep], method="auto", num_validate=1)
    assert both.method_used == "template+optimize"
    assert {g.method for g in both.grasps} == {"template", "optimize"}
    assert both.candidates == len(both.grasps) + both.approach_rejected
    assert np.all(np.diff([g.score for g in both.grasps]) <= 0)
    assert both.grasps[0].validation is not None and all(g.validation is None for g in both.grasps[1:])


def test_optimize_method_runs_the_optimizer_only():
    obj = GraspObject.from_mesh("box", trimesh.creation.box((0.06, 0.06, 0.1)))
    p, n = obj.surface_points(3000, seed=1)
    keep = n[:, 0] > 0.9
    r = generate_grasps(GraspScene(obj), p[keep], n[keep], method="optimize", num_validate=0)
    assert r.method_used == "optimize" and all(g.method == "optimize" for g in r.grasps)
    assert r.candidates == len(r.grasps) + r.approach_rejected
    assert np.all(np.diff([g.score for g in r.grasps]) <= 0)


@pytest.mark.slow
def test_a_candidate_whose_straight_approach_sweeps_through_the_bowl_is_kept_with_a_tilted_one():
    """On the grasp library's bowl the straight approach of most rim grasps passes a finger through
    the rim; approach_clear keeps them with a tilted direction along which the open hand clears the
    bowl, and drops only those no direction clears."""
    from zerodex.bench.grasp_objects import library_grasp_problem
    from zerodex.grasp.generate import (APPROACH_BACKS_M, APPROACH_DIRECTIONS_PALM, MAX_APPROACH_PENETRATION_M,
                                        approach_clear)
    from zerodex.grasp.template import TemplateSettings, sample_template_grasps

    problem = library_grasp_problem("bowl", 0)
    scene = GraspScene(problem.object)
    r = sample_template_grasps(scene, problem.region_points_obj, problem.region_normals_obj,
                               TemplateSettings(max_validations=0), None, None)
    grasps = r.grasps[:20]
    straight, dropped_straight = approach_clear(scene, grasps, directions_palm=APPROACH_DIRECTIONS_PALM[:1])
    kept, dropped = approach_clear(scene, grasps)
    assert dropped < dropped_straight and len(kept) > len(straight)
    tilted = [g for g in kept if not np.allclose(g.approach_palm, (0.0, 0.0, 1.0))]
    assert len(tilted) == len(kept) - len(straight) > 0
    for g in tilted:
        assert any(np.allclose(g.approach_palm, d) for d in APPROACH_DIRECTIONS_PALM[1:])
        assert scene.approach_penetration_m(g.T_obj_palm, g.q_pregrasp_rad, APPROACH_BACKS_M) > MAX_APPROACH_PENETRATION_M
        assert scene.approach_penetration_m(g.T_obj_palm, g.q_pregrasp_rad, APPROACH_BACKS_M,
                                            g.approach_palm) <= MAX_APPROACH_PENETRATION_M
    assert [g.label for g in kept] == [g.label for g in grasps if g.label in {k.label for k in kept}]  # order kept


def test_approach_clear_prefers_a_direction_the_filter_accepts_and_drops_nothing_for_it():
    from types import SimpleNamespace

    from zerodex.grasp import Grasp
    from zerodex.grasp.generate import APPROACH_DIRECTIONS_PALM, approach_clear

    every_way_clear = SimpleNamespace(approach_penetration_m=lambda *args, **kw: 0.0)
    grasps = tuple(Grasp("box", np.eye(4), np.zeros(6), np.zeros(6), np.zeros(6), (), "template", s) for s in (2.0, 1.0))
    seen = []

    def not_straight(T_obj_palm, q_open_rad, direction_palm):
        seen.append(tuple(direction_palm))
        return not np.allclose(direction_palm, (0.0, 0.0, 1.0))

    kept, dropped = approach_clear(every_way_clear, grasps, approach_filter=not_straight)
    assert dropped == 0 and [g.score for g in kept] == [2.0, 1.0]
    assert all(np.allclose(g.approach_palm, APPROACH_DIRECTIONS_PALM[1]) for g in kept)  # the first the filter takes
    assert seen[:2] == [APPROACH_DIRECTIONS_PALM[0], APPROACH_DIRECTIONS_PALM[1]]
    # a filter that takes no direction changes nothing: the first clear direction is kept
    kept, dropped = approach_clear(every_way_clear, grasps, approach_filter=lambda *a: False)
    assert dropped == 0 and all(np.allclose(g.approach_palm, (0.0, 0.0, 1.0)) for g in kept)
    # without a filter, as before
    kept, _ = approach_clear(every_way_clear, grasps)
    assert all(np.allclose(g.approach_palm, (0.0, 0.0, 1.0)) for g in kept)
