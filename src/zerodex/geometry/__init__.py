"""Cameras and rigs, projection, rays, triangulation and SE(3) helpers."""

from zerodex.geometry.batched_lift import BatchLiftResult, robust_lift_batch
from zerodex.geometry.camera import (
    Camera,
    Projection,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.errors import GeometryError, RigError
from zerodex.geometry.rays import RayCandidates, depth_grid, ray_candidates
from zerodex.geometry.rig import Rig, StereoPair
from zerodex.geometry.robust_lift import LiftResult, accepted, robust_lift
from zerodex.geometry.se3 import (
    AnchorAlignment,
    T_from_R_t,
    align_two_anchors,
    compose,
    interpolate,
    invert,
    matrix_to_quat_wxyz,
    quat_wxyz_to_matrix,
    rotation_angle_rad,
    slerp_wxyz,
    transform_points,
)
from zerodex.geometry.triangulation import Triangulation, triangulate, triangulate_dlt
from zerodex.geometry.vlm_coords import pixels_to_yx_1000, yx_1000_to_pixels
from zerodex.geometry.winding import points_inside_mesh, winding_numbers

__all__ = [
    "Camera",
    "GeometryError",
    "Projection",
    "Rig",
    "RigError",
    "StereoPair",
    "T_world_cam_look_at",
    "intrinsics_from_vertical_fov",
    "pixels_to_yx_1000",
    "yx_1000_to_pixels",
    "AnchorAlignment",
    "BatchLiftResult",
    "LiftResult",
    "RayCandidates",
    "T_from_R_t",
    "Triangulation",
    "accepted",
    "align_two_anchors",
    "compose",
    "depth_grid",
    "interpolate",
    "invert",
    "matrix_to_quat_wxyz",
    "quat_wxyz_to_matrix",
    "ray_candidates",
    "robust_lift",
    "robust_lift_batch",
    "rotation_angle_rad",
    "slerp_wxyz",
    "transform_points",
    "triangulate",
    "triangulate_dlt",
    "points_inside_mesh",
    "winding_numbers",
]
