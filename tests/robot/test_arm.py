"""The arm's table: seven joints, limits that contain home, torque limits."""

import numpy as np

from zerodex.robot.arm import ARM_JOINT_LIMITS_RAD, ARM_JOINT_NAMES, ARM_TORQUE_LIMIT_NM, HOME_QPOS_ARM


def test_home_lies_inside_the_joint_limits():
    limits = np.array(ARM_JOINT_LIMITS_RAD)
    assert limits.shape == (7, 2) and np.all(limits[:, 0] < limits[:, 1])
    assert np.all((limits[:, 0] < HOME_QPOS_ARM) & (np.array(HOME_QPOS_ARM) < limits[:, 1]))
    assert len(ARM_JOINT_NAMES) == len(ARM_TORQUE_LIMIT_NM) == 7
