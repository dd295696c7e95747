"""Errors of the simulated world: missing assets, bad robot commands, bad scene descriptions.

Every error `zerodex.sim` raises on purpose derives from `SimError`.
"""

from zerodex.errors import ZeroDexError


class SimError(ZeroDexError):
    """Raised by `zerodex.sim` for missing assets, malformed models or out-of-range commands."""
