"""Hand commands: normalized 0 .. 1 and driving-joint radians, and their checks."""

import numpy as np
import pytest

from zerodex.robot import hand_command as hand
from zerodex.robot.errors import RobotError


def test_normalized_command_maps_to_real_ranges_and_back():
    np.testing.assert_allclose(hand.normalized_to_rad(np.zeros(6)), 0.0)
    np.testing.assert_allclose(hand.normalized_to_rad(np.ones(6)), [1.47, 1.47, 1.47, 1.47, 0.6, 1.308])
    cmd = np.array([0.1, 0.3, 0.5, 0.7, 0.9, 0.25])
    np.testing.assert_allclose(hand.rad_to_normalized(hand.normalized_to_rad(cmd)), cmd, atol=1e-12)


@pytest.mark.parametrize(
    "bad",
    [np.full(6, 1.01), np.full(6, -0.01), np.zeros(5), np.array([0, 0, 0, 0, 0, np.nan])],
)
def test_normalized_command_rejects_bad_values(bad):
    with pytest.raises(RobotError, match="hand command"):
        hand.normalized_to_rad(bad)


def test_radian_command_outside_range_names_the_dof():
    with pytest.raises(RobotError, match="thumb_bend"):
        hand.check_command_rad(np.array([0, 0, 0, 0, 0.7, 0]))
