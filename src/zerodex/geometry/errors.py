"""Errors of the geometry layer: bad calibration input and degenerate geometry."""

from zerodex.errors import ZeroDexError


class GeometryError(ZeroDexError):
    """A geometric computation was asked of degenerate or invalid data."""


class RigError(GeometryError):
    """A camera or rig description is invalid; the message names the file, camera and field."""
