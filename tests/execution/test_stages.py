import pytest

from zerodex.execution.errors import ExecutionError
from zerodex.execution.stages import STAGES, StageFailure


@pytest.mark.parametrize("stage, reason, code", [
    ("grounding", "no_grasp_point", "grounding"),
    ("trajectory", "missing_apply_point", "no_trajectory"),
    ("grasps", "no_grasp", "no_grasp"),
    ("motion", "collision", "motion_infeasible:collision"),
    ("motion", "no_grasp", "no_grasp"),
    ("execution", "grasp_lost", "execution:grasp_lost"),
])
def test_failure_codes_are_the_benchmark_breakdown_keys(stage, reason, code):
    failure = StageFailure(stage, reason, "why")
    assert failure.code == code
    assert failure.to_json() == {"stage": stage, "reason": reason, "code": code, "detail": "why"}


def test_failure_rejects_unknown_stages_and_empty_reasons():
    with pytest.raises(ExecutionError, match="stage must be one of"):
        StageFailure("lunch", "x")
    with pytest.raises(ExecutionError, match="reason"):
        StageFailure("motion", "")


def test_stages_run_from_capture_to_observation():
    assert STAGES[0] == "capture" and STAGES[-1] == "observation"
    assert STAGES.index("grasps") < STAGES.index("motion") < STAGES.index("execution")
