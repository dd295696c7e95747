"""Errors of the execution layer: a broken run directory or stage record (not a failed task)."""

from zerodex.errors import ZeroDexError


class ExecutionError(ZeroDexError):
    """A run directory, a stage record or a pipeline input is broken; a failed task is a value."""
