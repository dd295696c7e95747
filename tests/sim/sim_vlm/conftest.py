"""Fixtures of the simulated VLM's tests (the toy world lives in sim_vlm_toy.py)."""

import pytest

from zerodex.sim.sim_vlm.truth import SimTruth

from .sim_vlm_toy import PICK_TASK, build_truth, toy_cameras


@pytest.fixture(scope="session")
def toy_truth() -> SimTruth:
    return build_truth(toy_cameras(), task=PICK_TASK)
