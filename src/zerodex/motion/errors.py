"""Errors of the motion layer: malformed inputs to planning (a failed plan is a value, not an error).

An infeasible motion is returned as `zerodex.motion.Infeasible`; `MotionError` is for broken
inputs (a trajectory of the wrong shape, an unknown object name) and for bugs we catch on purpose.
"""

from zerodex.errors import ZeroDexError


class MotionError(ZeroDexError):
    """Raised by `zerodex.motion` for malformed inputs: shapes, non-finite values, unknown names."""
