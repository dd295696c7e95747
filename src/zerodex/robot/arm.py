"""The xArm7 arm: joint names, joint limits, torque limits and the home pose.

Joint names are robosuite's (``xarm7/robot.xml``), before any robot prefix. The limits are the
arm's, as robosuite's model states them; the model builder writes them into the MJCF, so the
table here is the one place they come from (a test holds it equal to robosuite's file).
"""

from __future__ import annotations

ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
"""The arm's joints as named in robosuite's xarm7/robot.xml (before the robot prefix)."""

ARM_JOINT_LIMITS_RAD: tuple[tuple[float, float], ...] = (
    (-6.28319, 6.28319),
    (-2.059, 2.0944),
    (-6.28319, 6.28319),
    (-0.19198, 3.927),
    (-6.28319, 6.28319),
    (-1.69297, 3.14159),
    (-6.28319, 6.28319),
)
"""Lower and upper limit of each arm joint (rad), order `ARM_JOINT_NAMES`."""

ARM_TORQUE_LIMIT_NM: tuple[float, ...] = (50.0, 50.0, 32.0, 32.0, 32.0, 20.0, 20.0)
"""xArm7 joint torque limits (N m), on top of the gravity compensation."""

HOME_QPOS_ARM: tuple[float, ...] = (0.0, -0.35, 0.0, 0.9, 0.0, 1.25, 0.0)
"""Home: arm raised in front of the base, hand open pointing down (rad)."""

BASE_BODY = "base"
"""The arm's root body (welded to the world at the robot's base pose)."""
