"""The units of a hand command: (6,) driving-joint angles in radians, or normalized 0 .. 1.

Normalized: 0 = open, 1 = closed (thumb rotation: fully opposed), mapped linearly onto each
driving joint's range in `hand.py`. Every command that enters the robot is checked here.
"""

from __future__ import annotations

import numpy as np

from zerodex.robot.errors import RobotError
from zerodex.robot.hand import HAND_DOF_NAMES, as_hand_command, driver_ranges_rad


def normalized_to_rad(command_01: np.ndarray) -> np.ndarray:
    """Map a (6,) command in 0 (open) .. 1 (closed; thumb: fully rotated) to driver angles (rad).

    Values outside 0..1 raise RobotError.
    """
    cmd = as_hand_command(command_01, "normalized hand command")
    if np.any(cmd < 0.0) or np.any(cmd > 1.0):
        raise RobotError(f"normalized hand command: values must lie in 0..1, got {cmd.tolist()}")
    ranges = driver_ranges_rad()
    return ranges[:, 0] + cmd * (ranges[:, 1] - ranges[:, 0])


def rad_to_normalized(command_rad: np.ndarray) -> np.ndarray:
    """Inverse of `normalized_to_rad` (no range check: readings may overshoot slightly)."""
    cmd = as_hand_command(command_rad, "hand command")
    ranges = driver_ranges_rad()
    return (cmd - ranges[:, 0]) / (ranges[:, 1] - ranges[:, 0])


def check_command_rad(command_rad: np.ndarray, tolerance_rad: float = 1e-9) -> np.ndarray:
    """Validate a (6,) driver command in radians against the real hand's ranges; return it."""
    cmd = as_hand_command(command_rad, "hand command")
    ranges = driver_ranges_rad()
    bad = (cmd < ranges[:, 0] - tolerance_rad) | (cmd > ranges[:, 1] + tolerance_rad)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise RobotError(
            f"hand command: DoF {HAND_DOF_NAMES[i]!r} = {cmd[i]:.4f} rad is outside "
            f"[{ranges[i, 0]:.4f}, {ranges[i, 1]:.4f}]"
        )
    return cmd

