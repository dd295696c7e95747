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
