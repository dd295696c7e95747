"""The real rig: calibration (ChArUco boards, bundle adjustment), robot-to-world registration,
calibration file formats; capture, drivers and pose estimators (added by their own modules)."""

from zerodex.rig.board import BoardDetection, BoardSpec, CharucoTarget, WorldPlacement, board_to_toml, load_board
from zerodex.rig.bundle import BundleResult, CameraModel, Observation, bundle_adjust
from zerodex.rig.calibrate import (
    CalibrationResult,
    CameraReport,
    ImageReport,
    calibrate_from_detections,
    calibrate_rig,
    detect_images,
    load_calibration_images,
)
from zerodex.rig.calibration_report import detection_picture, report_markdown, write_calibration_report
from zerodex.rig.errors import RigCalibrationError
from zerodex.rig.formats import (
    load_kalibr,
    load_multical,
    rig_from_kalibr,
    rig_from_multical,
    rig_to_kalibr,
    rig_to_multical,
    save_kalibr,
    save_multical,
)
from zerodex.rig.hand_eye import Registration, T_base_flange, board_pose_in_world, register_robot

__all__ = [
    "BoardDetection",
    "BoardSpec",
    "BundleResult",
    "CalibrationResult",
    "CameraModel",
    "CameraReport",
    "CharucoTarget",
    "ImageReport",
    "Observation",
    "Registration",
    "RigCalibrationError",
    "T_base_flange",
    "board_pose_in_world",
    "detection_picture",
    "load_kalibr",
    "load_multical",
    "register_robot",
    "report_markdown",
    "rig_from_kalibr",
    "rig_from_multical",
    "rig_to_kalibr",
    "rig_to_multical",
    "save_kalibr",
    "save_multical",
    "write_calibration_report",
    "WorldPlacement",
    "board_to_toml",
    "bundle_adjust",
    "calibrate_from_detections",
    "calibrate_rig",
    "detect_images",
    "load_board",
    "load_calibration_images",
]

# Capture, drivers, safety, pose estimation and the real Env (zerodex.rig.capture ... real_env).
from zerodex.rig.capture import CaptureSet, RigCapture, capture_rig, grab_set, save_rig_capture  # noqa: E402
from zerodex.rig.driver_errors import (  # noqa: E402
    ArmBoundaryError,
    ArmCollisionError,
    ArmError,
    ArmEStopError,
    ArmJointLimitError,
    CaptureSourceError,
    DriverError,
    HandError,
    HandFaultError,
    PoseEstimationError,
    SafetyError,
    TrackingError,
)
from zerodex.rig.pose_estimation import (  # noqa: E402
    ArucoPoseEstimator,
    CatalogObject,
    HttpPoseEstimator,
    MarkerSpec,
    PoseEstimate,
    PoseEstimator,
    load_catalog,
)
from zerodex.rig.real_env import RealEnv  # noqa: E402
from zerodex.rig.safety import SafetyGuard, SafetyLimits, WorkspaceBox, slowed_to_caps  # noqa: E402
from zerodex.rig.sources import Frame, OpenCVSource, RealSenseSource, load_sources  # noqa: E402

__all__ += [
    "ArmBoundaryError", "ArmCollisionError", "ArmEStopError", "ArmError", "ArmJointLimitError", "ArucoPoseEstimator",
    "CaptureSet", "CaptureSourceError", "CatalogObject", "DriverError", "Frame", "HandError", "HandFaultError",
    "HttpPoseEstimator", "MarkerSpec", "OpenCVSource", "PoseEstimate", "PoseEstimationError", "PoseEstimator", "RealEnv",
    "RealSenseSource", "RigCapture", "SafetyError", "SafetyGuard", "SafetyLimits", "TrackingError", "WorkspaceBox",
    "capture_rig", "grab_set", "load_catalog", "load_sources", "save_rig_capture", "slowed_to_caps",
]
