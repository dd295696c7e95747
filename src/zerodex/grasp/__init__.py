"""Dexterous grasps for the Inspire RH56 on a grounded affordance region: hand model, sampler, validation."""

from zerodex.grasp.closing import ClosingResult, ClosingSettings, close_fingers
from zerodex.grasp.energy import BatchedHand, EnergyWeights, GraspEnergy, ObjectSDF
from zerodex.grasp.errors import GraspError
from zerodex.grasp.generate import METHODS, GenerationResult, generate_grasps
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
from zerodex.grasp.optimize import OptimizeResult, OptimizeSettings, optimize_grasps
from zerodex.grasp.quality import contact_wrenches, epsilon_metric
from zerodex.grasp.region import dense_region_samples, faces_of_vertices, sample_faces
from zerodex.grasp.scene import GraspObject, GraspScene, HandDrive, PhysicsSettings
from zerodex.grasp.support import DEFAULT_SUPPORT_CLEARANCE_M, SupportPlane
from zerodex.grasp.template import CylinderFit, TemplateResult, TemplateSettings, fit_cylinder, sample_template_grasps
from zerodex.grasp.validation import (
    AXES,
    AxisOutcome,
    SlipTrace,
    ValidationProtocol,
    ValidationResult,
    slip_trace,
    validate_grasp,
)

__all__ = [
    "AXES", "COUPLING_GAIN", "COUPLING_OFFSET_RAD", "FINGER_NAMES", "HAND_JOINT_NAMES", "AxisOutcome",
    "ClosingResult", "ClosingSettings", "CylinderFit", "Grasp", "GraspContact", "GraspError", "GraspObject",
    "GraspScene", "HandDrive", "HandModel", "LinkPoints", "PhysicsSettings", "SlipTrace", "SphereProxy",
    "TemplateResult", "TemplateSettings", "ValidationProtocol", "ValidationResult", "clip_command", "close_fingers",
    "command_from_normalized", "command_limits_rad", "contact_wrenches", "dense_region_samples", "epsilon_metric",
    "faces_of_vertices", "fit_cylinder", "joint_angles_12", "sample_faces", "sample_template_grasps", "slip_trace",
    "validate_grasp",
    "BatchedHand", "EnergyWeights", "GenerationResult", "GraspEnergy", "METHODS", "ObjectSDF", "OptimizeResult",
    "OptimizeSettings", "generate_grasps", "optimize_grasps", "DEFAULT_SUPPORT_CLEARANCE_M", "SupportPlane",
]
