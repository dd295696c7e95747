import numpy as np

from tests.grounding.test_grounder import HANDLE_WORLD, PLACE_WORLD, POINTS, OracleVLM, _capture, _known, _rig
from zerodex.bench.keypoint_truth import keypoint_errors
from zerodex.grounding.grounder import Grounder, GrounderConfig


def test_errors_use_the_refined_point_and_the_first_target_present():
    rig = _rig(3)
    result = Grounder(OracleVLM(rig, POINTS), GrounderConfig(affordance="off", mesh_aware=False)).ground_sync(_capture(rig), _known())
    rows = {r["label"]: r for r in keypoint_errors(result, {"grasp": HANDLE_WORLD, "destination": PLACE_WORLD})}
    assert rows["GRASP"]["target"] == "grasp" and rows["GRASP"]["error_m"] < 1e-6
    place = rows["WAYPOINT"]
    assert place["target"] == "destination" and place["error_unrefined_m"] < 1e-6
    assert np.isclose(place["error_m"], 0.02), "refinement lifted the placement out of the table by 2 cm"


def test_keypoints_without_a_target_have_no_error():
    rig = _rig(3)
    result = Grounder(OracleVLM(rig, POINTS), GrounderConfig(affordance="off", mesh_aware=False)).ground_sync(_capture(rig), _known())
    rows = keypoint_errors(result, {})
    assert all(r["error_m"] is None and r["target"] is None for r in rows)
