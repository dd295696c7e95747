"""Arm-hand motion on CPU: the planning model, tracking IK, transit planning, timing, the plan."""

from zerodex.motion.approach import APPROACH_DISTANCE_M, approach_poses, backed_off, retreat_poses
from zerodex.motion.errors import MotionError
from zerodex.motion.grasp_selection import GraspSelection, select_grasp
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.manipulation import HAND_RAMP_SPEED_RAD_S, HAND_SETTLE_S, ManipulationSettings, plan_manipulation
from zerodex.motion.plan import (
    CARRYING_KINDS,
    HOLDING_KINDS,
    SEGMENT_KINDS,
    GraspCandidate,
    MotionPlan,
    Segment,
    candidate_from_grasp,
    hold_command,
)
from zerodex.motion.press_slide import press_candidate, slide_trajectory
from zerodex.motion.robot_model import (
    SUPPORT_CLEARANCE_M,
    SUPPORT_NAMES,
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
from zerodex.motion.timing import CONTROL_RATE_HZ, TimedTrajectory, limit_violation, time_binding, time_free_path
from zerodex.motion.tracking_ik import JointTrajectory, TrackingTolerances, solve_palm_pose, track_palm_poses
from zerodex.motion.transit import JointPath, TransitSettings, check_path_densely, plan_transit

__all__ = [
    "APPROACH_DISTANCE_M",
    "CARRYING_KINDS",
    "CONTROL_RATE_HZ",
    "HAND_RAMP_SPEED_RAD_S",
    "HAND_SETTLE_S",
    "HOLDING_KINDS",
    "SEGMENT_KINDS",
    "SUPPORT_CLEARANCE_M",
    "SUPPORT_NAMES",
    "XARM7_ACCELERATION_LIMIT_RAD_S2",
    "XARM7_VELOCITY_LIMIT_RAD_S",
    "ArmLimits",
    "BoxObstacle",
    "Collision",
    "CollisionMode",
    "GraspCandidate",
    "GraspSelection",
    "Infeasible",
    "JointPath",
    "JointTrajectory",
    "ManipulationSettings",
    "MotionError",
    "MotionPlan",
    "Obstacle",
    "PlanningModel",
    "Segment",
    "TimedTrajectory",
    "TrackingTolerances",
    "TransitSettings",
    "approach_poses",
    "backed_off",
    "build_planning_model",
    "candidate_from_grasp",
    "check_path_densely",
    "hold_command",
    "limit_violation",
    "plan_manipulation",
    "press_candidate",
    "slide_trajectory",
    "plan_transit",
    "retreat_poses",
    "select_grasp",
    "solve_palm_pose",
    "table_box",
    "time_binding",
    "time_free_path",
    "track_palm_poses",
]
