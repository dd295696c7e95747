"""Errors of the object library: unknown categories, out-of-range parameters, unknown parts.

They derive from `zerodex.sim.errors.SimError`, so callers of `zerodex.sim` catch one base.
"""

from zerodex.sim.errors import SimError


class ObjectLibraryError(SimError):
    """A category, parameter or part asked of the object library does not exist or is out of range."""
