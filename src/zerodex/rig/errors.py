"""Errors of the real rig's calibration and registration: bad board files, too few detections."""

from zerodex.errors import ZeroDexError


class RigCalibrationError(ZeroDexError):
    """A board file, an image folder or a calibration cannot be used; the message says where and what."""
