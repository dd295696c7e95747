"""The xArm7 + Inspire RH56 description: MJCF assembly, hand coupling, limits, units, mounting."""

from zerodex.robot.arm import (
    ARM_JOINT_LIMITS_RAD,
    ARM_JOINT_NAMES,
    ARM_TORQUE_LIMIT_NM,
    BASE_BODY,
    HOME_QPOS_ARM,
)
from zerodex.robot.assets import RobotAssets, find_robosuite_dir, robot_assets
from zerodex.robot.errors import RobotError
from zerodex.robot.hand import (
    DISTAL_BODY_SUFFIX,
    HAND_DOF_NAMES,
    HAND_JOINTS,
    HandJoint,
    coupled_joint_angles,
    driver_joint,
    driver_ranges_rad,
)
from zerodex.robot.hand_command import check_command_rad, normalized_to_rad, rad_to_normalized
from zerodex.robot.mjcf import arm_description, build_robot_description, hand_description, mount_hand
from zerodex.robot.mounting import (
    FINGERTIP_SITES,
    FLANGE_SITE,
    HAND_PREFIX,
    PALM_SITE,
    T_FLANGE_PALM,
)

__all__ = [
    "ARM_JOINT_LIMITS_RAD",
    "ARM_JOINT_NAMES",
    "ARM_TORQUE_LIMIT_NM",
    "BASE_BODY",
    "DISTAL_BODY_SUFFIX",
    "FINGERTIP_SITES",
    "FLANGE_SITE",
    "HAND_DOF_NAMES",
    "HAND_JOINTS",
    "HAND_PREFIX",
    "HOME_QPOS_ARM",
    "PALM_SITE",
    "RobotAssets",
    "RobotError",
    "T_FLANGE_PALM",
    "HandJoint",
    "arm_description",
    "build_robot_description",
    "check_command_rad",
    "coupled_joint_angles",
    "driver_joint",
    "driver_ranges_rad",
    "find_robosuite_dir",
    "hand_description",
    "mount_hand",
    "normalized_to_rad",
    "rad_to_normalized",
    "robot_assets",
]
