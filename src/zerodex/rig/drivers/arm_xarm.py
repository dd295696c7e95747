"""The xArm7 through UFACTORY's `xarm-python-sdk` (`xarm.wrapper.XArmAPI`), in radians.

Modes: position mode (mode 0) for point-to-point moves (`move_to`, blocking), servo mode (mode 1)
for streamed trajectories (`begin_servo`, then one `servo(q)` per control tick: the controller
keeps only the latest target; it accepts at most 250 Hz, 100 Hz is the suggested rate, the pacing
is the driver layer's). On connect: motion enabled, the collision sensitivity set, self-collision
detection on and, when given, the reduced mode with its TCP boundary (fence) and joint speed cap.

Controller error codes become typed errors (`error_for_code`): 1-3 e-stop, 22 self-collision,
23 joint limit, 31 collision, 35 boundary; any other code, or an SDK call returning non-zero
without a controller error, is an `ArmError`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from zerodex.rig.driver_errors import (
    ArmBoundaryError,
    ArmCollisionError,
    ArmError,
    ArmEStopError,
    ArmJointLimitError,
    SafetyError,
)
from zerodex.robot import ARM_JOINT_LIMITS_RAD

#: The controller accepts servo targets at up to this rate; faster streams are refused here.
XARM_MAX_SERVO_RATE_HZ = 250.0
#: The rate we stream at unless told otherwise (the SDK's suggestion, and the motion stage's rate).
XARM_SERVO_RATE_HZ = 100.0
MODE_POSITION = 0
MODE_SERVO = 1
STATE_MOTION = 0
STATE_STOP = 4

#: Controller error code -> (error class, what it means).
CONTROLLER_ERRORS: dict[int, tuple[type[ArmError], str]] = {
    1: (ArmEStopError, "emergency stop button pressed"),
    2: (ArmEStopError, "emergency stop (the controller's IO)"),
    3: (ArmEStopError, "emergency stop (the three-state switch)"),
    22: (ArmCollisionError, "self-collision"),
    23: (ArmJointLimitError, "joint angle out of range"),
    31: (ArmCollisionError, "collision detected (abnormal current)"),
    35: (ArmBoundaryError, "the TCP left the safety boundary"),
}


def error_for_code(code: int, where: str, api_code: int = 0) -> ArmError:
    """The typed error of controller error `code` (0: an SDK failure without a controller error)."""
    if code in CONTROLLER_ERRORS:
        cls, text = CONTROLLER_ERRORS[code]
        return cls(f"{where}: controller error {code}: {text}", code=code, api_code=api_code)
    if code:
        return ArmError(f"{where}: controller error {code} (see the xArm controller error codes)", code=code, api_code=api_code)
    return ArmError(f"{where}: the SDK returned code {api_code}", code=0, api_code=api_code)


@dataclass(frozen=True)
class XArmSettings:
    """How the arm is set up on connect.

    collision_sensitivity    0 (off) .. 5 (most sensitive)
    tcp_boundary_mm          the reduced mode's TCP fence: x_max, x_min, y_max, y_min, z_max, z_min
                             in the base frame (mm), or None to leave the fence as configured
    reduced_joint_speed_rad_s  the reduced mode's joint speed cap, or None
    move_speed_rad_s, move_acc_rad_s2  speed and acceleration of position-mode moves
    move_timeout_s           how long a position move may take
    """

    collision_sensitivity: int = 3
    tcp_boundary_mm: tuple[float, float, float, float, float, float] | None = None
    reduced_joint_speed_rad_s: float | None = None
    move_speed_rad_s: float = 0.35
    move_acc_rad_s2: float = 2.0
    move_timeout_s: float = 60.0

    def __post_init__(self) -> None:
        if not (isinstance(self.collision_sensitivity, int) and 0 <= self.collision_sensitivity <= 5):
            raise SafetyError(f"xArm settings: collision_sensitivity must be an integer 0..5, got {self.collision_sensitivity!r}")
        if self.tcp_boundary_mm is not None:
            b = tuple(float(v) for v in self.tcp_boundary_mm)
            if len(b) != 6 or not all(np.isfinite(b)) or b[0] <= b[1] or b[2] <= b[3] or b[4] <= b[5]:
                raise SafetyError(f"xArm settings: tcp_boundary_mm must be x_max, x_min, y_max, y_min, z_max, z_min "
                                  f"with each max above its min, got {self.tcp_boundary_mm}")
            object.__setattr__(self, "tcp_boundary_mm", b)
        for name in ("move_speed_rad_s", "move_acc_rad_s2", "move_timeout_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise SafetyError(f"xArm settings: {name} must be positive, got {v}")
        if self.move_speed_rad_s > 1.0:
            raise SafetyError(f"xArm settings: position moves are capped at 1.0 rad/s, got {self.move_speed_rad_s}")
        if self.reduced_joint_speed_rad_s is not None and not (0 < self.reduced_joint_speed_rad_s <= np.pi):
            raise SafetyError(f"xArm settings: reduced_joint_speed_rad_s must lie in (0, pi], got {self.reduced_joint_speed_rad_s}")


class XArmArm:
    """One xArm7 over its SDK. `api_factory(ip, is_radian=True)` makes the client (the SDK's
    `XArmAPI` unless a test passes its double)."""

    def __init__(self, ip: str, settings: XArmSettings | None = None, api_factory: Callable[..., Any] | None = None) -> None:
        self.ip = ip
        self.settings = settings or XArmSettings()
        self._factory = api_factory
        self.api: Any = None
        self.where = f"xArm {ip}"
        self._limits = np.asarray(ARM_JOINT_LIMITS_RAD)

    # ------------------------------------------------------------------ set-up
    def connect(self) -> None:
        """Connect, refuse a controller that reports an error, enable motion, apply the settings,
        and leave the arm in position mode, ready."""
        factory = self._factory
        if factory is None:
            from xarm.wrapper import XArmAPI

            factory = XArmAPI
        try:
            self.api = factory(self.ip, is_radian=True)
        except Exception as exc:  # the SDK raises its own exceptions for an unreachable controller
            raise ArmError(f"{self.where}: cannot connect: {exc}") from None
        if not getattr(self.api, "connected", False):
            raise ArmError(f"{self.where}: cannot connect (no controller answered)")
        code = int(self.api.error_code or 0)
        if code:
            raise error_for_code(code, f"{self.where}: on connect (clear it on the controller, then retry)")
        s = self.settings
        self._call("motion_enable", enable=True)
        self._call("set_collision_sensitivity", s.collision_sensitivity)
        self._call("set_self_collision_detection", True)
        reduced = False
        if s.tcp_boundary_mm is not None:
            self._call("set_reduced_tcp_boundary", list(s.tcp_boundary_mm))
            self._call("set_fence_mode", True)
            reduced = True
        if s.reduced_joint_speed_rad_s is not None:
            self._call("set_reduced_max_joint_speed", float(s.reduced_joint_speed_rad_s), is_radian=True)
            reduced = True
        if reduced:
            self._call("set_reduced_mode", True)
        self._set_mode(MODE_POSITION)

    def close(self) -> None:
        if self.api is not None:
            try:
                self.api.disconnect()
            finally:
                self.api = None

    # ------------------------------------------------------------------ state
    def q_rad(self) -> np.ndarray:
        """(7,) joint angles, asked of the controller."""
        code, angles = self._api().get_servo_angle(is_radian=True)
        if code != 0:
            raise self._error("get_servo_angle", code)
        return self._seven(angles)

    def measured_q_rad(self) -> np.ndarray:
        """(7,) joint angles from the SDK's report stream (no round trip; for tracking every tick)."""
        return self._seven(self._api().angles)

    def check(self, where: str = "") -> None:
        """Raise the typed error of a controller error, if one is set."""
        code = int(self._api().error_code or 0)
        if code:
            raise error_for_code(code, f"{self.where}{': ' + where if where else ''}")

    # ------------------------------------------------------------------ motion
    def move_to(self, q_rad: np.ndarray) -> None:
        """Position mode: move to (7,) joint angles at the settings' speed and wait."""
        q = self._checked(q_rad, "move_to")
        self._set_mode(MODE_POSITION)
        s = self.settings
        self._call("set_servo_angle", angle=q.tolist(), speed=s.move_speed_rad_s, mvacc=s.move_acc_rad_s2,
                   is_radian=True, wait=True, timeout=s.move_timeout_s)
        self.check("after move_to")

    def begin_servo(self) -> None:
        """Servo mode, ready to stream targets."""
        self._set_mode(MODE_SERVO)

    def servo(self, q_rad: np.ndarray) -> None:
        """One streamed target (7,) rad (servo mode; the latest target wins)."""
        q = self._checked(q_rad, "servo")
        code = self._api().set_servo_angle_j(q.tolist(), is_radian=True)
        if code != 0:
            raise self._error("set_servo_angle_j", code)

    def end_servo(self) -> None:
        """Back to position mode (the arm holds its last target)."""
        self._set_mode(MODE_POSITION)

    def stop(self) -> None:
        """Stop now (state 4: the arm halts and holds); errors while stopping are not raised."""
        if self.api is None:
            return
        try:
            self.api.set_state(STATE_STOP)
        except Exception:  # stopping must never raise over the error that caused it
            pass

    # ------------------------------------------------------------------ private
    def _api(self) -> Any:
        if self.api is None:
            raise ArmError(f"{self.where}: not connected")
        return self.api

    def _set_mode(self, mode: int) -> None:
        self._call("set_mode", mode)
        self._call("set_state", STATE_MOTION)

    def _call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        ret = getattr(self._api(), name)(*args, **kwargs)
        code = ret[0] if isinstance(ret, (tuple, list)) else ret
        if code != 0:
            raise self._error(name, int(code))
        return ret

    def _error(self, call: str, api_code: int) -> ArmError:
        ctrl = int(getattr(self.api, "error_code", 0) or 0)
        return error_for_code(ctrl, f"{self.where}: {call}", api_code)

    def _seven(self, angles: Any) -> np.ndarray:
        q = np.asarray(list(angles)[:7], dtype=np.float64)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ArmError(f"{self.where}: joint angles are not 7 finite numbers: {angles!r}")
        return q

    def _checked(self, q_rad: np.ndarray, call: str) -> np.ndarray:
        q = np.asarray(q_rad, dtype=np.float64).reshape(-1)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise SafetyError(f"{self.where}: {call}: a target must be 7 finite angles, got {q.tolist()}")
        bad = (q < self._limits[:, 0]) | (q > self._limits[:, 1])
        if np.any(bad):
            j = int(np.flatnonzero(bad)[0])
            raise SafetyError(f"{self.where}: {call}: joint{j + 1} target {q[j]:.4f} rad is outside "
                              f"[{self._limits[j, 0]:.4f}, {self._limits[j, 1]:.4f}]; nothing was sent")
        return q
