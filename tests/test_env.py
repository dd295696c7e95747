"""The environment protocol's values: trajectories and execution reports check themselves."""

import numpy as np
import pytest

from zerodex.env import EnvError, ExecutionReport, RobotState, RobotTrajectory, TrajectorySpan


def _trajectory(n=5, spans=None):
    t = np.arange(n) * 0.01
    return RobotTrajectory(t, np.zeros((n, 7)), np.zeros((n, 7)), np.zeros((n, 6)),
                           spans if spans is not None else (TrajectorySpan("transit", 0, n),), 100.0)


def _state():
    return RobotState(np.zeros(7), np.zeros(6), np.zeros(6))


def test_trajectory_accepts_spans_that_cover_every_sample():
    traj = _trajectory(6, (TrajectorySpan("transit", 0, 2), TrajectorySpan("carry", 2, 6, holding="mug")))
    assert traj.duration_s == pytest.approx(0.05)
    assert traj.span_at(3).holding == "mug"
    assert traj.span_at(1).kind == "transit"


@pytest.mark.parametrize("spans", [
    (TrajectorySpan("transit", 0, 2),),                                    # leaves samples uncovered
    (TrajectorySpan("transit", 0, 2), TrajectorySpan("carry", 3, 5)),      # a gap
    (TrajectorySpan("transit", 0, 0), TrajectorySpan("carry", 0, 5)),      # an empty span
])
def test_trajectory_rejects_spans_that_do_not_tile_the_samples(spans):
    with pytest.raises(EnvError, match="span"):
        _trajectory(5, spans)


def test_trajectory_rejects_wrong_shapes_and_times():
    with pytest.raises(EnvError, match="hand_rad"):
        RobotTrajectory(np.arange(3) * 0.1, np.zeros((3, 7)), np.zeros((3, 7)), np.zeros((3, 5)), (), 10.0)
    with pytest.raises(EnvError, match="increasing"):
        RobotTrajectory(np.array([0.0, 0.0, 0.1]), np.zeros((3, 7)), np.zeros((3, 7)), np.zeros((3, 6)), (), 10.0)
    bad = np.zeros((3, 7))
    bad[1, 2] = np.nan
    with pytest.raises(EnvError, match="q_arm_rad"):
        RobotTrajectory(np.arange(3) * 0.1, bad, np.zeros((3, 7)), np.zeros((3, 6)), (), 10.0)


def test_report_needs_a_known_reason_exactly_when_it_failed():
    common = dict(failed_span=None, failed_at_s=None, detail="", max_tracking_error_rad=0.0, final_state=_state(),
                  hand_stalled=False, hand_fully_closed=False, duration_s=1.0, wall_s=1.0)
    ExecutionReport(completed=True, reason=None, **common)
    ExecutionReport(completed=False, reason="grasp_lost", **common)
    with pytest.raises(EnvError, match="reason"):
        ExecutionReport(completed=False, reason="dropped_it", **common)
    with pytest.raises(EnvError, match="completed"):
        ExecutionReport(completed=True, reason="timeout", **common)
