"""Errors of the simulated VLM: unknown or malformed noise profiles, captures without ground truth.

All derive from `SimError`; `MissingGroundTruthError` is also a `VLMConfigError`, so code that
sets up any VLM backend catches it like a missing API key.
"""

from zerodex.sim.errors import SimError
from zerodex.vlm.errors import VLMConfigError


class SimVLMError(SimError):
    """Raised by `zerodex.sim.sim_vlm` when it cannot answer a query from the ground truth it holds."""


class ProfileError(SimVLMError):
    """A noise profile is unknown, or its TOML file does not match the profile schema."""


class MissingGroundTruthError(SimVLMError, VLMConfigError):
    """The simulated VLM was given a capture or scene that carries no simulator ground truth."""
