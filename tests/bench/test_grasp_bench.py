"""The grasp benchmark: its rows (per method x region x category and "all"), the grounded region
from simulated-VLM boxes, and a small end-to-end run."""

import numpy as np
import pytest

from zerodex.bench.grasp import (
    GraspBenchReport,
    ObjectOutcome,
    grounded_region,
    report_rows,
    report_to_json,
    run_grasp_bench,
)
from zerodex.bench.grasp_objects import graspable_categories, library_grasp_problem

KEYS = {"method", "region", "category", "objects", "success_frac", "validated_frac", "contact_in_region_frac",
        "penetration_mm_mean", "candidates_per_s", "validated_per_s", "passes_per_s", "wall_s_per_object"}


def _outcome(category, passed, validated=2, method="template", region="truth"):
    return ObjectOutcome(method, region, category, 0, method, candidates=100, generate_s=2.0, validated=validated,
                         passed=passed, validate_s=1.0, contacts=4, contacts_in_region=3, penetrations_m=[0.001, 0.003])


def test_rows_aggregate_each_method_and_region_over_categories():
    outs = [_outcome("can", 1), _outcome("mug", 0), _outcome("can", 2, region="grounded")]
    outs.append(ObjectOutcome("optimize", "truth", "can", 0, error="not built"))
    rows = report_rows(GraspBenchReport(outs, [], 2, 2, 1.0))
    assert all(set(r) == KEYS for r in rows)
    all_truth = next(r for r in rows if r["method"] == "template" and r["region"] == "truth" and r["category"] == "all")
    assert all_truth["objects"] == 2 and all_truth["success_frac"] == 0.5 and all_truth["validated_frac"] == 0.25
    assert all_truth["contact_in_region_frac"] == 0.75 and all_truth["penetration_mm_mean"] == pytest.approx(2.0)
    assert all_truth["candidates_per_s"] == 50.0 and all_truth["validated_per_s"] == 2.0 and all_truth["passes_per_s"] == 0.5
    assert all_truth["wall_s_per_object"] == 3.0
    failed = next(r for r in rows if r["method"] == "optimize" and r["category"] == "all")
    assert failed["success_frac"] is None and failed["objects"] == 1
    outs[1].failures = {"squeeze": 1, "axis +fx": 1}
    doc = report_to_json(GraspBenchReport(outs, [], 2, 2, 1.0), {"cores": 2})
    assert set(doc) == {"machine", "vlm", "mass", "results", "unheld"} and "simulated VLM" in doc["vlm"]
    # the mug held nothing (its two candidates' failures listed), the optimizer failed to run
    assert [(u["category"], u["method"]) for u in doc["unheld"]] == [("mug", "template"), ("can", "optimize")]
    assert doc["unheld"][0]["failures"] == {"squeeze": 1, "axis +fx": 1} and doc["unheld"][1]["error"] == "not built"


def test_failure_kinds_name_the_step_or_the_axis():
    from zerodex.bench.grasp import failure_kind

    assert failure_kind("axis -tz: turned 21.4 deg") == "axis -tz"
    assert failure_kind("squeeze: moved 7.3 cm, turned 40.2 deg") == "squeeze"
    assert failure_kind("touch: thumb and 2 fingers needed, touching middle") == "touch"
    assert failure_kind(None) == "passed"


def test_graspable_categories_are_movable_with_a_grasp_part():
    cats = graspable_categories()
    assert "mug" in cats and "can" in cats and "stove" not in cats and "trash_bin" not in cats


@pytest.mark.slow
def test_grounded_region_of_the_can_lies_on_its_grasp_part(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    from scipy.spatial import cKDTree

    problem = library_grasp_problem("can", 0)
    p, n = grounded_region(problem, 0)
    assert len(p) > 100 and p.shape == n.shape
    near = cKDTree(problem.region_points_obj).query(p)[0] <= 0.01
    assert near.mean() > 0.8


@pytest.mark.slow
def test_a_small_run_validates_the_best_candidates_in_two_workers(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    report = run_grasp_bench(["can"], [0], ["optimize", "auto"], ["truth"], top_k=2, workers=2)
    opt, auto = report.outcomes
    assert (opt.method, auto.method) == ("optimize", "auto")
    assert auto.method_used in ("template", "template+optimize")  # auto: the template first, on any region
    assert opt.validated == 2 and opt.candidates > 10 and opt.error is None
    assert auto.validated == 2 and auto.error is None
    assert np.all(np.array(opt.penetrations_m) < 0.01)


@pytest.mark.slow
def test_the_command_prints_its_json_and_a_table_naming_the_objects_no_grasp_holds(monkeypatch):
    """`zerodex bench grasp` end to end on one small object, one method, the truth region."""
    import json

    from typer.testing import CliRunner

    from zerodex.cli.app import app

    monkeypatch.setenv("MUJOCO_GL", "egl")
    args = ["bench", "grasp", "--categories", "can", "--methods", "template", "--regions", "truth", "--top-k", "2",
            "--workers", "1"]
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert {"machine", "vlm", "mass", "results", "unheld"} <= set(doc)
    rows = {(r["category"], r["method"]): r for r in doc["results"]}
    assert rows[("all", "template")]["objects"] == 1 and rows[("can", "template")]["validated_frac"] is not None
    held = rows[("can", "template")]["success_frac"] == 1.0
    assert held == (doc["unheld"] == [])
    table = CliRunner().invoke(app, args)
    assert table.exit_code == 0, table.output
    assert "grasp benchmark" in table.output and "template" in table.output and "machine" in table.output.lower()
    bad = CliRunner().invoke(app, ["bench", "grasp", "--methods", "best"])
    assert bad.exit_code != 0 and "best" in bad.output
