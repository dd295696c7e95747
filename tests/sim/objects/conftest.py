"""Shared fixtures of the object-library tests: settling an object alone on a table plane."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from zerodex.sim.objects import ObjectModel, single_object_spec


def _settle(obj: ObjectModel, seconds: float = 1.0, drop_height_m: float = 0.003):
    model = single_object_spec(obj, drop_height_m=drop_height_m).compile()
    data = mujoco.MjData(model)
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return model, data


def _tilt_deg(quat_wxyz) -> float:
    _, x, y, _ = quat_wxyz
    zz = 1.0 - 2.0 * (x * x + y * y)
    return float(np.degrees(np.arccos(np.clip(zz, -1.0, 1.0))))


@pytest.fixture
def settle():
    """settle(obj, seconds=1.0, drop_height_m=0.003) -> (model, data) after simulating obj dropped on a plane."""
    return _settle


@pytest.fixture
def tilt_deg():
    """tilt_deg(quat_wxyz) -> angle in degrees between a body's z axis and the world z axis."""
    return _tilt_deg
