"""Typed errors of the real rig's capture, drivers, safety checks and pose estimators.

Every driver error carries `reason`, the `zerodex.env.EXECUTION_FAILURES` entry that a real
environment's `ExecutionReport` gives for it (a collision stop is "collision", an e-stop, a
boundary stop or a refused safety check "stopped", anything else "driver_error").
"""

from __future__ import annotations

from zerodex.errors import ZeroDexError


class DriverError(ZeroDexError):
    """A robot driver failed: the message names the device, the call and the code."""

    reason = "driver_error"


class ArmError(DriverError):
    """The xArm controller or its SDK reported an error; `code` is the controller error code
    (0 when the SDK call itself failed), `api_code` the SDK's return code."""

    def __init__(self, message: str, code: int = 0, api_code: int = 0) -> None:
        super().__init__(message)
        self.code = code
        self.api_code = api_code


class ArmEStopError(ArmError):
    """Controller errors 1-3: an emergency stop (button, or the controller's own)."""

    reason = "stopped"


class ArmCollisionError(ArmError):
    """Controller error 22 (self-collision) or 31 (collision detected by the current sensing)."""

    reason = "collision"


class ArmJointLimitError(ArmError):
    """Controller error 23: a joint target outside the joint's range."""


class ArmBoundaryError(ArmError):
    """Controller error 35: the TCP left the reduced-mode boundary (the fence) and the arm stopped."""

    reason = "stopped"


class HandError(DriverError):
    """The Inspire hand did not answer, or reported a fault bit (see `HandFaultError`)."""


class HandFaultError(HandError):
    """The hand's ERROR register has a bit set on at least one DoF; `faults` maps DoF -> names."""

    def __init__(self, message: str, faults: dict[str, tuple[str, ...]]) -> None:
        super().__init__(message)
        self.faults = faults


class SafetyError(DriverError):
    """A safety check refused a command before anything was sent (workspace, joint speed, joint
    limits, the start too far from the arm), or a person refused the confirmation."""

    reason = "stopped"


class TrackingError(DriverError):
    """The arm left its trajectory by more than the allowed error; the driver stopped it."""

    reason = "tracking_error"


class CaptureSourceError(ZeroDexError):
    """A camera source could not be opened or read, or its configuration is wrong."""


class PoseEstimationError(ZeroDexError):
    """A pose estimator could not run: a bad catalogue entry, a service that fails, a bad answer."""
