"""The triangulation benchmark: seeded synthetic rigs, the methods' ranking, JSON shape, the CLI."""

import json
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from zerodex.bench.triangulation import (
    BenchReport,
    make_table_rig,
    outlier_count,
    report_table,
    report_to_json,
    run_triangulation_bench,
    summarize,
    summary_line,
    widest_axis_pair,
)
from zerodex.cli.app import app
from zerodex.geometry import (
    Camera,
    GeometryError,
    Rig,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)

JSON_ROW_KEYS = {"method", "views", "sigma_px", "outlier_frac", "median_mm", "p90_mm", "us_per_point"}


@pytest.fixture(scope="module")
def small_report() -> BenchReport:
    return run_triangulation_bench(points=40, seed=3, views=(3, 5), sigmas_px=(2.0,), outlier_fracs=(0.0, 0.4))


def test_outlier_count_rounds_half_up():
    assert [outlier_count(v, 0.4) for v in (2, 3, 4, 5, 6)] == [1, 1, 2, 2, 2]
    assert [outlier_count(v, 0.2) for v in (2, 3, 4, 5, 6)] == [0, 1, 1, 1, 1]
    assert outlier_count(6, 0.0) == 0


def test_table_rigs_are_seeded_and_see_the_table():
    a = make_table_rig(4, np.random.default_rng(1))
    b = make_table_rig(4, np.random.default_rng(1))
    assert a.names == ("cam0", "cam1", "cam2", "cam3")
    assert all(np.array_equal(x.T_world_cam, y.T_world_cam) for x, y in zip(a, b))
    for cam in a:
        assert (cam.width, cam.height) == (640, 480)
        assert cam.project(np.array([0.0, 0.0, 0.1])).in_image[0]


def test_widest_axis_pair_uses_the_optical_axes_only():
    K = intrinsics_from_vertical_fov(640, 480, 1.0)
    eyes = {"a": (1.0, 0.0, 0.5), "b": (0.7, 0.7, 0.5), "c": (-1.0, 0.05, 0.5)}
    rig = Rig(tuple(Camera(n, K, 640, 480, T_world_cam_look_at(e, (0, 0, 0))) for n, e in eyes.items()))
    assert widest_axis_pair(rig) == (0, 2)


def test_robust_methods_beat_plain_dlt_under_outliers(small_report):
    rows = {(r.method, r.views, r.outlier_frac): r for r in small_report.rows}
    assert len(small_report.rows) == 2 * 2 * len(small_report.methods)
    for views in (3, 5):
        ours, dlt = rows["ours", views, 0.4], rows["dlt", views, 0.4]
        assert ours.median_mm < 0.2 * dlt.median_mm
        # Without outliers the lift refines on every view: it is the all-view DLT + refinement.
        assert rows["ours", views, 0.0].median_mm == pytest.approx(rows["dlt", views, 0.0].median_mm, rel=0.05)
    if "pycolmap" in small_report.methods:
        for views in (3, 5):
            assert rows["ours", views, 0.4].median_mm <= 1.2 * rows["pycolmap", views, 0.4].median_mm


def test_the_batched_lift_gives_ours_points_and_a_time_per_point(small_report):
    for r in small_report.rows:
        if r.method != "ours":
            continue
        batched = small_report.row("ours_batched", r.views, r.sigma_px, r.outlier_frac)
        assert batched is not None and batched.points == r.points
        # Equal points to rounding: the same errors, to a nanometre.
        assert batched.median_mm == pytest.approx(r.median_mm, abs=1e-6)
        assert batched.p90_mm == pytest.approx(r.p90_mm, abs=1e-6)
        assert batched.failed_frac == r.failed_frac
        assert 0.0 < batched.us_per_point
    s = summarize(small_report)
    assert "ours_batched_us_per_point_6_views_max" not in s  # no 6-view rows in this report
    six = run_triangulation_bench(points=16, seed=3, views=(6,), sigmas_px=(1.0,), outlier_fracs=(0.2,), methods=("ours_batched", "pycolmap"))
    s6 = summarize(six)
    assert s6["ours_batched_us_per_point_6_views_max"] > 0
    assert "ours_batched at 6 views" in summary_line(six, points=16, seed=3)
    if "pycolmap" in six.methods:
        assert "against pycolmap's" in summary_line(six, points=16, seed=3)


def test_same_seed_same_errors(small_report):
    again = run_triangulation_bench(points=40, seed=3, views=(3, 5), sigmas_px=(2.0,), outlier_fracs=(0.0, 0.4))
    assert [(r.method, r.median_mm, r.p90_mm) for r in again.rows] == [(r.method, r.median_mm, r.p90_mm) for r in small_report.rows]
    other = run_triangulation_bench(points=40, seed=4, views=(3,), sigmas_px=(2.0,), outlier_fracs=(0.0,), methods=("ours",))
    assert other.rows[0].median_mm != small_report.row("ours", 3, 2.0, 0.0).median_mm


def test_json_has_exactly_the_documented_keys(small_report):
    obj = report_to_json(small_report, {"cpu": "test"})
    assert set(obj) == {"machine", "results"}
    assert all(set(row) == JSON_ROW_KEYS for row in obj["results"])
    json.dumps(obj, allow_nan=False)
    s = summarize(small_report)
    assert s["ours_over_dlt_median_max"] < 0.2
    assert report_table(small_report).row_count == len(small_report.rows)


def test_two_views_with_one_outlier_cannot_be_recovered():
    report = run_triangulation_bench(points=30, seed=0, views=(2,), sigmas_px=(1.0,), outlier_fracs=(0.4,), methods=("ours", "dlt"))
    for row in report.rows:
        assert row.outlier_views == 1
        assert row.median_mm is None or row.median_mm > 50.0
    assert any("no method can recover" in note for note in report.notes)


def test_missing_pycolmap_is_skipped_with_a_note(monkeypatch):
    monkeypatch.setitem(sys.modules, "pycolmap", None)  # import raises ImportError
    report = run_triangulation_bench(points=2, seed=0, views=(3,), sigmas_px=(1.0,), outlier_fracs=(0.0,))
    assert "pycolmap" not in report.methods
    assert {r.method for r in report.rows} == {"ours", "ours_batched", "dlt", "opencv"}
    assert any("pycolmap is not installed" in note for note in report.notes)


def test_bad_arguments_raise():
    with pytest.raises(GeometryError, match="at least one point"):
        run_triangulation_bench(points=0)
    with pytest.raises(GeometryError, match="unknown benchmark method"):
        run_triangulation_bench(points=1, methods=("magic",))


def test_cli_json_prints_one_object():
    result = CliRunner().invoke(app, ["bench", "triangulation", "--json", "--points", "2", "--seed", "1"])
    assert result.exit_code == 0, result.output
    obj = json.loads(result.stdout)
    assert set(obj) == {"machine", "results"}
    assert "cores" in obj["machine"]
    assert len(obj["results"]) == 5 * 3 * 3 * len({r["method"] for r in obj["results"]})
    assert {r["views"] for r in obj["results"]} == {2, 3, 4, 5, 6}
    assert all(set(r) == JSON_ROW_KEYS for r in obj["results"])


def test_cli_table_ends_with_the_summary_line():
    result = CliRunner().invoke(app, ["bench", "triangulation", "--points", "2"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.strip().splitlines()
    assert "Triangulation" in result.stdout and "machine:" in result.stdout
    assert "configurations x 2 points" in " ".join(lines[-3:])
