"""The real robot's drivers: the xArm7 (xarm-python-sdk), the Inspire RH56 (Modbus), and the driver layer."""

from zerodex.rig.drivers.arm_xarm import XARM_MAX_SERVO_RATE_HZ, XARM_SERVO_RATE_HZ, XArmArm, XArmSettings, error_for_code
from zerodex.rig.drivers.driver import CommandLog, MoveResult, RobotDriver, SimulatedClock
from zerodex.rig.drivers.hand_inspire import HandReading, InspireHand, rad_to_units, unit_table, units_to_rad

__all__ = [
    "XARM_MAX_SERVO_RATE_HZ",
    "XARM_SERVO_RATE_HZ",
    "CommandLog",
    "HandReading",
    "InspireHand",
    "MoveResult",
    "RobotDriver",
    "SimulatedClock",
    "XArmArm",
    "XArmSettings",
    "error_for_code",
    "rad_to_units",
    "unit_table",
    "units_to_rad",
]
