"""Errors of the grasp layer: malformed inputs (a grasp that fails validation is a value, not an error).

A candidate that does not hold is returned with its validation outcome and reason;
`GraspError` is for broken inputs (wrong shapes, non-finite values, empty regions, bad meshes).
"""

from zerodex.errors import ZeroDexError


class GraspError(ZeroDexError):
    """Raised by `zerodex.grasp` for malformed inputs: shapes, non-finite values, unusable meshes."""
