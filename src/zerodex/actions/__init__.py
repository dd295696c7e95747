"""Bag of Atomic Actions: stored tool skills, their two-anchor alignment onto a scene, and the
object trajectory the motion stage tracks (a pick-and-place transfer or an aligned skill)."""

from zerodex.actions.errors import ActionError, ActionFileError, ActionNotFoundError
from zerodex.actions.trajectory import TRANSFER, NoTrajectory, ObjectTrajectory
from zerodex.actions.transfer import transfer_trajectory

__all__ = [
    "TRANSFER",
    "ActionError",
    "ActionFileError",
    "ActionNotFoundError",
    "NoTrajectory",
    "ObjectTrajectory",
    "transfer_trajectory",
]
