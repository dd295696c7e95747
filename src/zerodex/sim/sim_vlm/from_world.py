"""Conversion of the simulated world's scenes and ground truth into the simulated VLM's `SimTruth`."""

from __future__ import annotations

from typing import Any

from zerodex.sim.sim_vlm.truth import SimTruth


def truth_from_source(source: Any) -> SimTruth | None:
    """The `SimTruth` of a simulator scene or ground truth; None when `source` carries none."""
    if isinstance(source, SimTruth):
        return source
    return None
