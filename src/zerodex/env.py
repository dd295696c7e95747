"""The environment the pipeline acts in: a simulator or a real rig behind one protocol.

`Env` captures calibrated images, names the known objects and executes a `RobotTrajectory` (timed
arm joint targets and hand commands, the low-floor form of a motion plan), answering with an
`ExecutionReport` of what a real robot can sense. Diagnostics only a simulator can read (the true
object pose) go to `ExecutionReport.sim_only` and are read by `bench/` alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from zerodex.capture import Capture
from zerodex.errors import ZeroDexError
from zerodex.known_objects import KnownObject

#: Why an execution stopped short. `grasp_lost`: the hand lost (or never got) what it should hold;
#: `collision`: contact the plan did not allow (or a controller's collision stop); `tracking_error`:
#: the arm left its trajectory by more than the allowed error; `timeout`: the trajectory did not end
#: in time; `stopped`: a user or a safety check stopped the robot; `driver_error`: a driver fault.
EXECUTION_FAILURES = ("grasp_lost", "collision", "tracking_error", "timeout", "stopped", "driver_error")


class EnvError(ZeroDexError):
    """A broken trajectory or an environment that cannot do what was asked."""


@dataclass(frozen=True)
class TrajectorySpan:
    """A named piece of a `RobotTrajectory`: samples [start, stop) of kind `kind` (a motion
    segment kind: transit, approach, close, carry, skill, put_down, release, retreat, return), `holding` the name of
    the object the hand should hold during it (None when empty), `binding` when its timing is the
    skill's."""

    kind: str
    start: int
    stop: int
    holding: str | None = None
    binding: bool = False


@dataclass(frozen=True, eq=False)
class RobotTrajectory:
    """Timed arm and hand targets at a fixed control rate.

    t_s            (N,) sample times from the start, seconds, increasing
    q_arm_rad      (N, 7) xArm7 joint targets
    qd_arm_rad_s   (N, 7) joint velocity feed-forward
    hand_rad       (N, 6) hand driver targets, RH56 order (robot.HAND_DOF_NAMES)
    spans          the pieces in order, covering all samples
    rate_hz        the control rate the samples were made at
    """

    t_s: np.ndarray
    q_arm_rad: np.ndarray
    qd_arm_rad_s: np.ndarray
    hand_rad: np.ndarray
    spans: tuple[TrajectorySpan, ...]
    rate_hz: float

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        n = len(t)
        if t.ndim != 1 or n < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise EnvError(f"robot trajectory: t_s must be (N,) finite and increasing, got shape {t.shape}")
        for name, width in (("q_arm_rad", 7), ("qd_arm_rad_s", 7), ("hand_rad", 6)):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (n, width) or not np.all(np.isfinite(a)):
                raise EnvError(f"robot trajectory: {name} must be ({n}, {width}) and finite, got {a.shape}")
            object.__setattr__(self, name, a)
        object.__setattr__(self, "t_s", t)
        if not np.isfinite(self.rate_hz) or self.rate_hz <= 0:
            raise EnvError(f"robot trajectory: rate_hz must be positive, got {self.rate_hz}")
        at = 0
        for span in self.spans:
            if span.start != at or span.stop <= span.start:
                raise EnvError(f"robot trajectory: span {span.kind!r} [{span.start}, {span.stop}) does not "
                               f"continue at sample {at}")
            at = span.stop
        if self.spans and at != n:
            raise EnvError(f"robot trajectory: spans cover {at} of {n} samples")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def span_at(self, index: int) -> TrajectorySpan | None:
        """The span holding sample `index`, or None when there are no spans."""
        for span in self.spans:
            if span.start <= index < span.stop:
                return span
        return None


@dataclass(frozen=True)
class RobotState:
    """What the robot reports of itself: arm joint angles (7,), hand driver angles (6,) in radians,
    and hand forces (6,) in the hand's own unit (newtons in the simulator; the RH56 reports grams)."""

    q_arm_rad: np.ndarray
    hand_rad: np.ndarray
    hand_force: np.ndarray


@dataclass(frozen=True)
class ExecutionReport:
    """The outcome of `Env.execute`, from what a real robot senses.

    completed               the whole trajectory ran to its end without a failure
    reason                  one of EXECUTION_FAILURES when not completed
    failed_span             the kind of the span where it stopped, or None
    failed_at_s             the trajectory time where it stopped, or None
    detail                  one line for people
    max_tracking_error_rad  the largest |q_measured - q_target| of any arm joint
    final_state             the robot's state at the end
    hand_stalled            the hand stopped short of its target (it closed on something)
    hand_fully_closed       the hand reached its closed limit (it closed on nothing)
    duration_s              trajectory time executed
    wall_s                  wall-clock time it took
    sim_only                diagnostics read from simulator truth (object slip, true poses); only
                            `bench/` reads them, the pipeline never does
    artefacts               files written while executing (a video, a log), by role
    trace                   what the robot sensed at every control sample, by name: t_s (N,) and,
                            for example, tracking_error_rad (N,), hand_rad (N, 6), hand_force (N, 6)
    """

    completed: bool
    reason: str | None
    failed_span: str | None
    failed_at_s: float | None
    detail: str
    max_tracking_error_rad: float
    final_state: RobotState
    hand_stalled: bool
    hand_fully_closed: bool
    duration_s: float
    wall_s: float
    sim_only: dict[str, object] = field(default_factory=dict)
    artefacts: dict[str, str] = field(default_factory=dict)
    trace: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.completed and self.reason is not None:
            raise EnvError(f"execution report: a completed execution has no failure reason, got {self.reason!r}")
        if not self.completed and self.reason not in EXECUTION_FAILURES:
            raise EnvError(f"execution report: reason must be one of {EXECUTION_FAILURES}, got {self.reason!r}")


@runtime_checkable
class Env(Protocol):
    """A simulator or a real rig, as the pipeline sees it."""

    def capture(self) -> Capture:
        """One calibrated set of images (and depth where a camera has it) with the known objects."""
        ...

    def known_objects(self) -> tuple[KnownObject, ...]:
        """The objects with known shape and estimated pose (a pose estimator's, with its error)."""
        ...

    def robot_state(self) -> RobotState:
        """The robot's current joint angles and hand state."""
        ...

    def T_world_base(self) -> np.ndarray:
        """(4, 4) the arm's base in the world frame (the sim's layout; a real rig's registration)."""
        ...

    def execute(self, trajectory: RobotTrajectory) -> ExecutionReport:
        """Run the trajectory on the robot and report what happened."""
        ...
