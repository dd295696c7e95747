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


def test_independent_check_catches_a_thin_plate_the_coarse_check_steps_over():
    from zerodex.bench.motion import INDEPENDENT_STEP_RAD, _fails_independent_check
    from zerodex.motion import BoxObstacle, check_path_densely
    from tests.motion.helpers import planning_model, table

    probe = planning_model()
    home = probe.home_q_arm_rad
    T_palm = probe.T_world_palm(home)
    T_plate = np.eye(4)
    T_plate[:3, 3] = T_palm[:3, 3]
    radial = T_palm[:2, 3] - probe.T_world_base[:2, 3]
    yaw = np.arctan2(radial[1], radial[0])
    T_plate[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]  # the plate's x along the radius
    plate = BoxObstacle("plate", T_plate, np.array([0.08, 0.0025, 0.08]))
    judge = planning_model([table(), plate], clearance_m=0.0)
    q_a, q_b = home.copy(), home.copy()
    q_a[0] -= 0.25
    q_b[0] += 0.35
    assert judge.first_collision(q_a) is None and judge.first_collision(q_b) is None
    path = np.stack([q_a, q_b])
    assert check_path_densely(judge, path, step_rad=0.6) is None  # only the ends: the plate is missed
    assert _fails_independent_check(judge, path, judge.default_mode())
    assert check_path_densely(judge, path, step_rad=INDEPENDENT_STEP_RAD).reason.endswith("plate")
