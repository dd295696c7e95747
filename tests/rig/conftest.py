"""Fixtures of the rig tests: a simulated clock, the Inspire emulator on a loopback port, small trajectories."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from zerodex.env import RobotTrajectory, TrajectorySpan
from zerodex.rig.drivers.driver import SimulatedClock
from zerodex.robot import HOME_QPOS_ARM, driver_ranges_rad

from tests.rig.doubles import InspireEmulator


@pytest.fixture(autouse=True)
def _quiet_pymodbus():
    logging.getLogger("pymodbus").setLevel(logging.ERROR)
    yield


@pytest.fixture
def clock() -> SimulatedClock:
    return SimulatedClock(100.0)


@pytest.fixture
def emulator():
    with InspireEmulator() as emu:
        yield emu


def sweep_trajectory(seconds: float = 1.0, rate_hz: float = 100.0, dq_rad: float = 0.3, close_hand: bool = True,
                     holding: str | None = None) -> RobotTrajectory:
    """Joint 1 turns by dq_rad from home (smooth), the hand closes halfway through its range."""
    n = int(round(seconds * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    q = np.tile(np.asarray(HOME_QPOS_ARM), (n, 1))
    q[:, 0] += dq_rad * s
    qd = np.zeros_like(q)
    qd[:, 0] = dq_rad * 0.5 * np.pi / t[-1] * np.sin(np.pi * t / t[-1])
    r = driver_ranges_rad()
    hand = np.tile(r[:, 0], (n, 1))
    if close_hand:
        hand += (s[:, None] * 0.5) * (r[:, 1] - r[:, 0])[None]
    half = n // 2
    spans = (TrajectorySpan("approach", 0, half), TrajectorySpan("carry", half, n, holding))
    return RobotTrajectory(t, q, qd, hand, spans, rate_hz)
