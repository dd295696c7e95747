"""Errors of the robot description: missing assets, malformed models, commands outside the limits.

Every error `zerodex.robot` raises on purpose derives from `RobotError`.
"""

from zerodex.errors import ZeroDexError


class RobotError(ZeroDexError):
    """Raised by `zerodex.robot` for missing assets, malformed models or out-of-range commands."""
