"""Cameras and rigs, projection, rays, triangulation and SE(3) helpers."""

from zerodex.geometry.camera import (
    Camera,
    Projection,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.errors import GeometryError, RigError
from zerodex.geometry.rig import Rig, StereoPair
from zerodex.geometry.vlm_coords import pixels_to_yx_1000, yx_1000_to_pixels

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
]
