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
from zerodex.rig.errors import RigCalibrationError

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
    "RigCalibrationError",
    "WorldPlacement",
    "board_to_toml",
    "bundle_adjust",
    "calibrate_from_detections",
    "calibrate_rig",
    "detect_images",
    "load_board",
    "load_calibration_images",
]
