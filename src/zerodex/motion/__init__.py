"""Arm-hand motion on CPU: the planning model, tracking IK, transit planning, timing, the plan."""

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import (
    XARM7_ACCELERATION_LIMIT_RAD_S2,
    XARM7_VELOCITY_LIMIT_RAD_S,
    ArmLimits,
    BoxObstacle,
    Collision,
    CollisionMode,
    Obstacle,
    PlanningModel,
    build_planning_model,
    table_box,
)

__all__ = [
    "XARM7_ACCELERATION_LIMIT_RAD_S2",
    "XARM7_VELOCITY_LIMIT_RAD_S",
    "ArmLimits",
    "BoxObstacle",
    "Collision",
    "CollisionMode",
    "Infeasible",
    "MotionError",
    "Obstacle",
    "PlanningModel",
    "build_planning_model",
    "table_box",
]
