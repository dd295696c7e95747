"""Small scenes shared by the grounding tests: cameras looking at a table-top origin."""

from __future__ import annotations

import numpy as np

from zerodex.geometry.camera import Camera, T_world_cam_look_at, intrinsics_from_vertical_fov

WIDTH, HEIGHT = 640, 480


def look_at_camera(name: str, eye_world, target_world=(0.0, 0.0, 0.05), width: int = WIDTH, height: int = HEIGHT,
                   vfov_deg: float = 55.0) -> Camera:
    K = intrinsics_from_vertical_fov(width, height, np.deg2rad(vfov_deg))
    return Camera(name, K, width, height, T_world_cam_look_at(eye_world, target_world))


def ring_of_cameras(n: int, radius_m: float = 0.9, height_m: float = 0.7) -> list[Camera]:
    """n cameras on a circle around the origin, all looking at (0, 0, 0.05)."""
    cams = []
    for k in range(n):
        a = -np.pi / 2 + 2 * np.pi * k / n
        cams.append(look_at_camera(f"cam{k}", [radius_m * np.cos(a), radius_m * np.sin(a), height_m]))
    return cams


def textured_image(seed: int, width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    """(H, W, 3) uint8 smooth random colour texture."""
    import cv2

    rng = np.random.default_rng(seed)
    img = (rng.random((height, width, 3)) * 255).astype(np.uint8)
    img = cv2.GaussianBlur(img, (0, 0), 6)
    return np.clip((img.astype(np.float64) - 128) * 4 + 128, 0, 255).astype(np.uint8)
