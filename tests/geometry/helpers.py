"""Small camera factories shared by the geometry tests."""

import numpy as np

from zerodex.geometry import Camera, T_world_cam_look_at, intrinsics_from_vertical_fov


def make_camera(name="cam", eye=(1.0, -1.0, 1.0), target=(0.0, 0.0, 0.0), width=640, height=480, vfov_deg=60.0, dist=()):
    K = intrinsics_from_vertical_fov(width, height, np.deg2rad(vfov_deg))
    return Camera(name, K, width, height, T_world_cam_look_at(np.array(eye), np.array(target)), np.array(dist, dtype=float))
