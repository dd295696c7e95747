"""The simulated VLM: answers VLM queries from simulator ground truth through a seeded noise profile."""

from zerodex.sim.sim_vlm import registration as _registration  # noqa: F401  (registers "sim" with zerodex.vlm)
from zerodex.sim.sim_vlm.backend import SimulatedVLM, coerce_truth
from zerodex.sim.sim_vlm.errors import (
    MissingGroundTruthError,
    ProfileError,
    SimVLMError,
)
from zerodex.sim.sim_vlm.profile import (
    NoiseProfile,
    load_profile,
    parse_profile,
    profile_names,
)
from zerodex.sim.sim_vlm.seed_key import (
    POSITION_PRECISION_M,
    QUATERNION_PRECISION,
    SeedKey,
)
from zerodex.sim.sim_vlm.truth import (
    LabelledView,
    ObjectSurfaces,
    SimTruth,
    SurfaceTruth,
    TaskTruth,
)

__all__ = [
    "POSITION_PRECISION_M",
    "QUATERNION_PRECISION",
    "LabelledView",
    "MissingGroundTruthError",
    "NoiseProfile",
    "ObjectSurfaces",
    "ProfileError",
    "SeedKey",
    "SimTruth",
    "SimVLMError",
    "SimulatedVLM",
    "SurfaceTruth",
    "TaskTruth",
    "coerce_truth",
    "load_profile",
    "parse_profile",
    "profile_names",
]
