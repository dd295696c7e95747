"""The real rig as a `zerodex.env.Env`: its cameras, a pose estimator, and the robot's drivers.

`capture()` grabs one synchronised set (`zerodex.rig.capture`), `known_objects()` estimates the
catalogue's poses on the latest capture (a capture is taken first if there is none), and
`execute(trajectory)` streams the trajectory through the `RobotDriver` and answers with an
`ExecutionReport`: a driver error becomes its reason (`collision`, `stopped`, `tracking_error`,
`driver_error`), a hand that closed on nothing while holding becomes `grasp_lost`. Ctrl-C is not
a report: the driver stops the robot and the interrupt goes on to the caller. With
`slow_to_cap`, a trajectory faster than the driver's joint speed caps is stretched in time to fit
them (`zerodex.rig.safety.slowed_to_caps`) instead of being refused.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from zerodex.capture import Capture
from zerodex.env import EnvError, ExecutionReport, RobotState, RobotTrajectory
from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import rigid_transform
from zerodex.known_objects import KnownObject
from zerodex.rig.capture import MAX_SPREAD_S, RigCapture, capture_rig
from zerodex.rig.driver_errors import DriverError, PoseEstimationError
from zerodex.rig.drivers.driver import RobotDriver
from zerodex.rig.pose_estimation import CatalogObject, PoseEstimate, PoseEstimator
from zerodex.rig.safety import slowed_to_caps
from zerodex.rig.sources import CameraSource


class RealEnv:
    """rig, sources (one per rig camera), driver, and optionally an estimator with its catalogue
    and the robot base's registration in the world frame (T_world_base, 4x4)."""

    def __init__(self, rig: Rig, sources: dict[str, CameraSource], driver: RobotDriver,
                 estimator: PoseEstimator | None = None, catalog: Sequence[CatalogObject] = (), instruction: str = "",
                 max_spread_s: float = MAX_SPREAD_S, T_world_base: np.ndarray | None = None, slow_to_cap: bool = False) -> None:
        self.rig, self.sources, self.driver = rig, sources, driver
        self._T_world_base = None if T_world_base is None else rigid_transform(T_world_base, "real rig: T_world_base")
        self.estimator, self.catalog = estimator, tuple(catalog)
        self.instruction, self.max_spread_s = instruction, max_spread_s
        self.last_capture: RigCapture | None = None
        self.last_estimate: PoseEstimate | None = None
        self.slow_to_cap = bool(slow_to_cap)
        #: How much the last executed trajectory was slowed to fit the caps (1.0: not at all).
        self.last_slowed_by = 1.0

    def capture(self) -> Capture:
        self.last_capture = capture_rig(self.rig, self.sources, self.instruction, self.max_spread_s)
        return self.last_capture.capture

    def known_objects(self) -> tuple[KnownObject, ...]:
        if not self.catalog:
            return ()
        if self.estimator is None:
            raise PoseEstimationError("real rig: the catalogue has objects but no pose estimator was given")
        capture = self.last_capture.capture if self.last_capture is not None else self.capture()
        self.last_estimate = self.estimator.estimate(capture, self.catalog)
        return self.last_estimate.objects

    def robot_state(self) -> RobotState:
        return self.driver.state()

    def T_world_base(self) -> np.ndarray:
        if self._T_world_base is None:
            raise EnvError("real rig: the robot base is not registered in the world frame (give T_world_base: "
                           "register it with the board held in the hand, see docs/real-rig.md)")
        return self._T_world_base.copy()

    def execute(self, trajectory: RobotTrajectory) -> ExecutionReport:
        t0 = time.perf_counter()
        self.last_slowed_by = 1.0
        if self.slow_to_cap:
            trajectory, self.last_slowed_by = slowed_to_caps(trajectory, self.driver.guard.limits.joint_speed_cap_rad_s)
        try:
            result = self.driver.move_joints(trajectory)
        except DriverError as exc:
            traj, i = self.driver.last_trajectory, self.driver.last_sample
            at_s = float(traj.t_s[i]) if traj is not None and i >= 0 else None
            span = traj.span_at(i) if traj is not None and i >= 0 else None
            return ExecutionReport(False, exc.reason, span.kind if span else None, at_s, f"{type(exc).__name__}: {exc}",
                                   self.driver.last_max_tracking_error_rad, self._state_or_nan(), False, False, at_s or 0.0,
                                   time.perf_counter() - t0)
        state = self._state_or_nan()
        if result.completed:
            detail = f"{result.samples_sent} targets at {result.rate_hz:g} Hz" + (" after a move to the start" if result.moved_to_start else "")
            return ExecutionReport(True, None, None, None, detail, result.max_tracking_error_rad, state, result.hand_stalled,
                                   result.hand_fully_closed, result.duration_s, time.perf_counter() - t0)
        return ExecutionReport(False, result.stop_reason, result.stopped_span, result.stopped_at_s,
                               f"the hand closed on nothing during {result.stopped_span}", result.max_tracking_error_rad, state,
                               result.hand_stalled, result.hand_fully_closed, result.duration_s, time.perf_counter() - t0)

    def _state_or_nan(self) -> RobotState:
        try:
            return self.driver.state()
        except DriverError:
            return RobotState(np.full(7, np.nan), np.full(6, np.nan), np.full(6, np.nan))
