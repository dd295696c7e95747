"""Errors of the Bag of Atomic Actions: malformed action files and inputs, unknown actions.

A trajectory that cannot be built from what the grounding gave (a point the VLM did not give) is a
value, `zerodex.actions.NoTrajectory`, not an error; these are for broken inputs and files.
"""

from zerodex.errors import ZeroDexError


class ActionError(ZeroDexError):
    """Raised by `zerodex.actions` for malformed actions, action files and trajectory inputs."""


class ActionFileError(ActionError):
    """An action's TOML or .npz file is unreadable or wrong; the message names the file and field."""


class ActionNotFoundError(ActionError):
    """No action of that name (or for that skill category) is in the store."""
