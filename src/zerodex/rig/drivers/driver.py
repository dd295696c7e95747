"""The small driver layer of the real rig: `move_joints(trajectory)`, `hand_command(q6)`, `state()`, `stop()`.

`RobotDriver` streams a `zerodex.env.RobotTrajectory` to an arm backend (`XArmArm`, servo mode at
`rate_hz`, never above 250 Hz) and a hand backend (`InspireHand`, angle targets in RH56 units),
after the `SafetyGuard` has passed the whole trajectory (joint ranges, workspace box by forward
kinematics, joint speed caps, hand ranges) and a person has confirmed the run's first motion.
While streaming it watches the arm's controller errors and tracking, and the hand's fault bits
and whether it still holds what a span says it holds. Any exception, Ctrl-C included, stops the
arm and holds the hand where it is (never opening it), then propagates.

Dry run: `RecordingArm` and `RecordingHand` take the backends' place, follow every command
exactly, and record (and print, through `CommandLog.echo`) what would have been sent; with a
`SimulatedClock` a dry run takes no wall-clock time.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from zerodex.env import RobotState, RobotTrajectory
from zerodex.errors import ZeroDexError
from zerodex.rig.driver_errors import DriverError, SafetyError, TrackingError
from zerodex.rig.drivers.arm_xarm import XARM_MAX_SERVO_RATE_HZ, XARM_SERVO_RATE_HZ
from zerodex.rig.drivers.hand_inspire import (
    UNITS_OPEN,
    HandReading,
    rad_to_units,
    units_to_rad,
)
from zerodex.rig.safety import SafetyGuard, TrajectoryCheck, resampled


class ArmBackend(Protocol):
    def connect(self) -> None: ...
    def close(self) -> None: ...
    def q_rad(self) -> np.ndarray: ...
    def measured_q_rad(self) -> np.ndarray: ...
    def check(self, where: str = "") -> None: ...
    def move_to(self, q_rad: np.ndarray) -> None: ...
    def begin_servo(self) -> None: ...
    def servo(self, q_rad: np.ndarray) -> None: ...
    def end_servo(self) -> None: ...
    def stop(self) -> None: ...


class HandBackend(Protocol):
    def connect(self, speed_units: int = 500, force_limit_units: int = 500) -> None: ...
    def close(self) -> None: ...
    def command_units(self, units: np.ndarray) -> None: ...
    def hold(self) -> np.ndarray: ...
    def reading(self) -> HandReading: ...
    def check(self, reading: HandReading | None = None) -> None: ...


# ---------------------------------------------------------------------------- time and logs
class SimulatedClock:
    """A clock whose `sleep` advances it: dry runs and tests take no wall-clock time."""

    def __init__(self, start_s: float = 0.0) -> None:
        self.t_s = float(start_s)

    def now(self) -> float:
        return self.t_s

    def sleep(self, dt_s: float) -> None:
        self.t_s += max(0.0, float(dt_s))


@dataclass
class CommandLog:
    """What was (or in a dry run would have been) sent: one dict per command, in order.
    `echo(line)` is called for every command but the servo stream, of which every
    `echo_every`-th target is echoed."""

    events: list[dict[str, Any]] = field(default_factory=list)
    echo: Callable[[str], None] | None = None
    echo_every: int = 100

    def add(self, t_s: float, device: str, call: str, **args: Any) -> None:
        event = {"t_s": round(float(t_s), 6), "device": device, "call": call, **args}
        self.events.append(event)
        if self.echo is None:
            return
        if call == "servo" and args.get("index", 0) % self.echo_every:
            return
        shown = " ".join(f"{k}={_short(v)}" for k, v in args.items())
        self.echo(f"[dry run] t={t_s:8.3f}s {device}.{call} {shown}")

    def count(self, device: str, call: str) -> int:
        return sum(1 for e in self.events if e["device"] == device and e["call"] == call)


class RecordingArm:
    """Dry-run arm: records each command; its joints follow every target exactly."""

    def __init__(self, log: CommandLog, clock: Callable[[], float], q_start_rad: np.ndarray) -> None:
        self.log, self._clock = log, clock
        self.q = np.asarray(q_start_rad, dtype=np.float64).reshape(7).copy()
        self.mode = 0
        self._servo_index = 0

    def connect(self) -> None:
        self.log.add(self._clock(), "arm", "connect")

    def close(self) -> None:
        pass

    def q_rad(self) -> np.ndarray:
        return self.q.copy()

    def measured_q_rad(self) -> np.ndarray:
        return self.q.copy()

    def check(self, where: str = "") -> None:
        pass

    def move_to(self, q_rad: np.ndarray) -> None:
        self.mode = 0
        self.q = np.asarray(q_rad, dtype=np.float64).copy()
        self.log.add(self._clock(), "arm", "move_to", q_rad=self.q.round(5).tolist())

    def begin_servo(self) -> None:
        self.mode = 1
        self._servo_index = 0
        self.log.add(self._clock(), "arm", "set_mode", mode=1)

    def servo(self, q_rad: np.ndarray) -> None:
        self.q = np.asarray(q_rad, dtype=np.float64).copy()
        self.log.add(self._clock(), "arm", "servo", index=self._servo_index, q_rad=self.q.round(5).tolist())
        self._servo_index += 1

    def end_servo(self) -> None:
        self.mode = 0
        self.log.add(self._clock(), "arm", "set_mode", mode=0)

    def stop(self) -> None:
        self.log.add(self._clock(), "arm", "stop")


class RecordingHand:
    """Dry-run hand: records each command; its angles reach every target at once."""

    def __init__(self, log: CommandLog, clock: Callable[[], float]) -> None:
        self.log, self._clock = log, clock
        self.angles = np.full(6, UNITS_OPEN, dtype=np.int64)
        self.last_target_units: np.ndarray | None = None

    def connect(self, speed_units: int = 500, force_limit_units: int = 500) -> None:
        self.log.add(self._clock(), "hand", "connect", speed_units=speed_units, force_limit_units=force_limit_units)

    def close(self) -> None:
        pass

    def command_units(self, units: np.ndarray) -> None:
        u = np.asarray(units, dtype=np.int64).reshape(6)
        self.angles = u.copy()
        self.last_target_units = u.copy()
        self.log.add(self._clock(), "hand", "angle_set", units=u.tolist())

    def hold(self) -> np.ndarray:
        self.log.add(self._clock(), "hand", "hold", units=self.angles.tolist())
        return self.angles.copy()

    def reading(self) -> HandReading:
        return HandReading(self.angles.copy(), np.zeros(6), np.full(6, 2), np.zeros(6, dtype=np.int64))

    def check(self, reading: HandReading | None = None) -> None:
        pass


# ---------------------------------------------------------------------------- the driver
@dataclass(frozen=True)
class MoveResult:
    """How a `move_joints` ended.

    completed              every sample was sent and the hand still held what it should
    stop_reason            None, or "grasp_lost" when a holding span found the hand closed on nothing
    samples_sent           servo targets sent (of `samples_total`, at `rate_hz`)
    stopped_at_s           trajectory time of the last target sent when it stopped early
    stopped_span           the kind of the span it stopped in
    max_tracking_error_rad the largest gap between the measured joints and the recent targets
    late_ticks             control ticks that started more than one period late
    hand_writes            ANGLE_SET commands sent
    hand_stalled, hand_fully_closed   from the last hand reading (see HandReading)
    moved_to_start         a position move took the arm to the first sample first
    check                  what the safety check measured
    """

    completed: bool
    stop_reason: str | None
    samples_sent: int
    samples_total: int
    rate_hz: float
    stopped_at_s: float | None
    stopped_span: str | None
    max_tracking_error_rad: float
    late_ticks: int
    hand_writes: int
    hand_stalled: bool
    hand_fully_closed: bool
    moved_to_start: bool
    check: TrajectoryCheck
    duration_s: float


class RobotDriver:
    """The arm and the hand of a rig behind one small interface, every command checked first.

    rate_hz              servo stream rate (default 100 Hz; at most 250 Hz)
    hand_every           send the hand's target every this many ticks (when it changed)
    poll_every           read the hand (faults, grasp) every this many ticks
    tracking_limit_rad   stop when a joint is further than this from all of the last 3 targets
    watch_grasp          stop with "grasp_lost" when a holding span finds the hand closed on
                         nothing (off in dry runs: a recording hand cannot feel an object)
    clock, sleep         time source and pause (a SimulatedClock's for dry runs and tests)
    """

    def __init__(self, arm: ArmBackend, hand: HandBackend, guard: SafetyGuard, *, rate_hz: float = XARM_SERVO_RATE_HZ,
                 hand_every: int = 5, poll_every: int = 10, tracking_limit_rad: float = 0.1,
                 watch_grasp: bool = True, clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
                 log: CommandLog | None = None) -> None:
        if not (np.isfinite(rate_hz) and 0 < rate_hz <= XARM_MAX_SERVO_RATE_HZ):
            raise SafetyError(f"robot driver: the servo rate must lie in (0, {XARM_MAX_SERVO_RATE_HZ:g}] Hz, got {rate_hz}")
        if hand_every < 1 or poll_every < 1:
            raise SafetyError("robot driver: hand_every and poll_every must be at least 1")
        self.arm, self.hand, self.guard = arm, hand, guard
        self.rate_hz = float(rate_hz)
        self.hand_every, self.poll_every = int(hand_every), int(poll_every)
        self.tracking_limit_rad = float(tracking_limit_rad)
        self.watch_grasp = bool(watch_grasp)
        self.clock, self.sleep = clock, sleep
        self.log = log
        self._connected = False
        #: The last trajectory streamed (resampled) and the index of the last target sent (-1: none),
        #: so that whoever catches a driver error can say where it stopped.
        self.last_trajectory: RobotTrajectory | None = None
        self.last_sample = -1
        #: The largest tracking error of the last (or current) stream so far, rad.
        self.last_max_tracking_error_rad = 0.0

    @classmethod
    def dry_run(cls, q_start_rad: np.ndarray, guard: SafetyGuard | None = None, echo: Callable[[str], None] | None = None,
                **kwargs: Any) -> RobotDriver:
        """A driver on recording backends and a simulated clock: nothing is sent anywhere."""
        clock = SimulatedClock()
        log = CommandLog(echo=echo, echo_every=int(round(kwargs.get("rate_hz", XARM_SERVO_RATE_HZ))))
        guard = guard or SafetyGuard(dry_run=True)
        guard.dry_run = True
        return cls(RecordingArm(log, clock.now, q_start_rad), RecordingHand(log, clock.now), guard,
                   watch_grasp=False, clock=clock.now, sleep=clock.sleep, log=log, **kwargs)

    # ------------------------------------------------------------------ life cycle
    def connect(self, hand_speed_units: int = 500, hand_force_limit_units: int = 500) -> None:
        self.arm.connect()
        self.hand.connect(hand_speed_units, hand_force_limit_units)
        self._connected = True

    def close(self) -> None:
        try:
            self.arm.close()
        finally:
            self.hand.close()

    # ------------------------------------------------------------------ the interface
    def state(self) -> RobotState:
        reading = self.hand.reading()
        return RobotState(self.arm.q_rad(), units_to_rad(reading.angles_units), reading.forces_g.astype(np.float64))

    def stop(self) -> None:
        """Stop the arm and hold the hand where it is; never raises (it runs on the error path)."""
        try:
            self.arm.stop()
        except Exception:
            pass
        try:
            self.hand.hold()
        except Exception:
            pass

    def hand_command(self, q_hand_rad: np.ndarray) -> np.ndarray:
        """Send one hand command (6,) rad (checked; confirmed if it is the run's first motion);
        returns the RH56 units sent."""
        units = self._hand_units(np.asarray(q_hand_rad, dtype=np.float64)[None])[0]
        self.guard.confirm_first_motion(f"send the hand to {units.tolist()} (RH56 units, 1000 open)?")
        try:
            self.hand.command_units(units)
        except BaseException:
            self.stop()
            raise
        return units

    def move_joints(self, trajectory: RobotTrajectory) -> MoveResult:
        """Stream `trajectory` (resampled to the driver's rate) after the safety checks and the
        confirmation; a large gap from the arm's state to the first sample is first closed by a
        checked position move. Raises DriverError subclasses (the arm is stopped first)."""
        traj = resampled(trajectory, self.rate_hz)
        self.last_trajectory, self.last_sample = traj, -1
        self.last_max_tracking_error_rad = 0.0
        check = self.guard.check_trajectory(traj)
        hand_units = self._hand_units(traj.hand_rad)
        q_now = self.arm.q_rad()
        gap = float(np.max(np.abs(q_now - traj.q_arm_rad[0])))
        move_first = gap > self.guard.limits.start_tolerance_rad
        if move_first:
            self.guard.check_move(q_now, traj.q_arm_rad[0], "move to the trajectory's first sample")
        self.guard.confirm_first_motion(
            f"run {traj.duration_s:.1f} s of arm motion ({len(traj.t_s)} targets at {self.rate_hz:g} Hz, peak joint speed "
            f"{max(check.peak_joint_speed_rad_s):.2f} rad/s)" + (f" after a position move of {gap:.3f} rad to its start" if move_first else "")
            + "?")
        try:
            return self._stream(traj, hand_units, check, move_first)
        except BaseException:
            self.stop()
            raise

    # ------------------------------------------------------------------ private
    def _hand_units(self, hand_rad: np.ndarray) -> np.ndarray:
        try:
            return np.stack([rad_to_units(h) for h in hand_rad])
        except ZeroDexError as exc:
            raise SafetyError(f"hand command refused: {exc}") from None

    def _stream(self, traj: RobotTrajectory, hand_units: np.ndarray, check: TrajectoryCheck, move_first: bool) -> MoveResult:
        q = traj.q_arm_rad
        n = len(q)
        dt = 1.0 / self.rate_hz
        if move_first:
            self.arm.move_to(q[0])
        hand_writes = 0
        if not np.array_equal(getattr(self.hand, "last_target_units", None), hand_units[0]):
            self.hand.command_units(hand_units[0])
            hand_writes += 1
        last_units = hand_units[0]
        self.arm.begin_servo()
        max_err, late, reading = 0.0, 0, None
        t0 = self.clock()
        for i in range(n):
            delay = t0 + i * dt - self.clock()
            if delay > 0:
                self.sleep(delay)
            elif delay < -dt:
                late += 1
            self.arm.servo(q[i])
            self.last_sample = i
            if (i % self.hand_every == 0 or i == n - 1) and not np.array_equal(hand_units[i], last_units):
                self.hand.command_units(hand_units[i])
                last_units = hand_units[i]
                hand_writes += 1
            self.arm.check(f"at t = {traj.t_s[i]:.3f} s")
            if i > 0:
                recent = q[max(0, i - 3):i]
                err = float(np.min(np.max(np.abs(self.arm.measured_q_rad()[None] - recent), axis=1)))
                max_err = max(max_err, err)
                self.last_max_tracking_error_rad = max_err
                if err > self.tracking_limit_rad:
                    raise TrackingError(f"arm tracking error {err:.3f} rad at t = {traj.t_s[i]:.3f} s exceeds "
                                        f"{self.tracking_limit_rad:.3f} rad; stopped")
            if i % self.poll_every == 0 or i == n - 1:
                reading = self.hand.reading()
                self.hand.check(reading)
                span = traj.span_at(i)
                if span is not None and span.holding and self.watch_grasp and _closed_on_nothing(reading):
                    self.stop()
                    return MoveResult(False, "grasp_lost", i + 1, n, self.rate_hz, float(traj.t_s[i]), span.kind, max_err, late,
                                      hand_writes, reading.stalled, reading.fully_closed, move_first, check,
                                      float(traj.t_s[i] - traj.t_s[0]))
        self.arm.end_servo()
        reading = reading or self.hand.reading()
        return MoveResult(True, None, n, n, self.rate_hz, None, None, max_err, late, hand_writes, reading.stalled,
                          reading.fully_closed, move_first, check, traj.duration_s)


def _closed_on_nothing(reading: HandReading) -> bool:
    """While it should hold something, the four fingers are at their closed limit and no DoF
    pushes on anything: whatever they held is gone."""
    return reading.fully_closed and not reading.stalled


def _short(v: Any) -> str:
    if isinstance(v, list) and len(v) > 3:
        return "[" + ",".join(f"{x:.3f}" if isinstance(x, float) else str(x) for x in v) + "]"
    return str(v)


__all__ = [
    "ArmBackend",
    "CommandLog",
    "DriverError",
    "HandBackend",
    "MoveResult",
    "RecordingArm",
    "RecordingHand",
    "RobotDriver",
    "SimulatedClock",
]
