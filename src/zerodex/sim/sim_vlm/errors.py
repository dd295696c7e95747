"""Errors of the simulated VLM: unknown or malformed noise profiles, captures without ground truth.

Both derive from `SimError`, so callers catching the simulator's errors catch these too.
"""

from zerodex.sim.errors import SimError


class SimVLMError(SimError):
    """Raised by `zerodex.sim.sim_vlm` when it cannot answer a query from the ground truth it holds."""


class ProfileError(SimVLMError):
    """A noise profile is unknown, or its TOML file does not match the profile schema."""


class MissingGroundTruthError(SimVLMError):
    """The simulated VLM was given a capture or scene that carries no simulator ground truth."""
