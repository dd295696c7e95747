"""Dexterous grasps for the Inspire RH56 on a grounded affordance region: hand model, sampler, validation."""

from zerodex.grasp.closing import ClosingResult, ClosingSettings, close_fingers
from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp, GraspContact
from zerodex.grasp.hand_model import (
    COUPLING_GAIN,
    COUPLING_OFFSET_RAD,
    FINGER_NAMES,
    HAND_JOINT_NAMES,
    HandModel,
    LinkPoints,
    SphereProxy,
    clip_command,
    command_from_normalized,
    command_limits_rad,
    joint_angles_12,
)
from zerodex.grasp.scene import GraspObject, GraspScene, HandDrive, PhysicsSettings
from zerodex.grasp.template import CylinderFit, TemplateResult, TemplateSettings, fit_cylinder, sample_template_grasps
from zerodex.grasp.validation import AXES, AxisOutcome, ValidationProtocol, ValidationResult, validate_grasp

__all__ = [
    "AXES", "COUPLING_GAIN", "COUPLING_OFFSET_RAD", "FINGER_NAMES", "HAND_JOINT_NAMES", "AxisOutcome",
    "ClosingResult", "ClosingSettings", "CylinderFit", "Grasp", "GraspContact", "GraspError", "GraspObject",
    "GraspScene", "HandDrive", "HandModel", "LinkPoints", "PhysicsSettings", "SphereProxy", "TemplateResult",
    "TemplateSettings", "ValidationProtocol", "ValidationResult", "clip_command", "close_fingers",
    "command_from_normalized", "command_limits_rad", "fit_cylinder", "joint_angles_12", "sample_template_grasps",
    "validate_grasp",
]
