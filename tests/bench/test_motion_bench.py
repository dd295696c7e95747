import numpy as np

from zerodex.bench.motion import MotionBenchReport, Outcome, _resample, _samples_along, report_rows, report_to_json


def test_rows_count_success_false_feasible_and_an_all_row_per_planner():
    report = MotionBenchReport([
        Outcome("home_to_pregrasp", "rrt", True, True, 10.0, cpu_ms=5.0, path_length_rad=1.0, min_clearance_mm=20.0),
        Outcome("home_to_pregrasp", "rrt", True, False, 5000.0, cpu_ms=4000.0),
        Outcome("infeasible_far", "mink", False, False, 3.0),
        Outcome("infeasible_far", "mink", False, True, 4.0, false_feasible=True),
        Outcome("tracking", "mink", True, True, 50.0, tracking_ms_per_waypoint=0.5, tracking_cpu_ms_per_waypoint=0.4),
    ])
    rows = {(r["family"], r["planner"]): r for r in report_rows(report)}
    assert rows[("home_to_pregrasp", "rrt")]["success_frac"] == 0.5
    assert rows[("home_to_pregrasp", "rrt")]["plan_ms_median"] == 2505.0
    far = rows[("infeasible_far", "mink")]
    assert far["success_frac"] == 0.5 and far["false_feasible"] == 1 and far["feasible_success_frac"] is None
    assert rows[("all", "mink")]["problems"] == 3 and rows[("all", "rrt")]["problems"] == 2
    assert rows[("tracking", "mink")]["tracking_cpu_ms_per_waypoint"] == 0.4
    doc = report_to_json(report, {"cpu": "x"})
    assert doc["machine"]["cpu"] == "x" and all(r["suite"] == "ours" for r in doc["results"])


def test_path_samples_and_resampling_keep_the_ends():
    path = np.array([np.zeros(7), np.ones(7), 2 * np.ones(7)])
    samples = _samples_along(path, 5)
    assert np.allclose(samples[0], 0) and np.allclose(samples[-1], 2) and np.allclose(samples[2], 1)
    T = np.repeat(np.eye(4)[None], 3, axis=0)
    T[:, 0, 3] = [0.0, 1.0, 3.0]
    R = _resample(T, 5)
    assert R.shape == (5, 4, 4) and R[0, 0, 3] == 0.0 and R[-1, 0, 3] == 3.0
