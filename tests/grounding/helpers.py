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


def mug_world(center_xy=(0.0, 0.0), table_z: float = 0.0):
    """A mug from primitives: body cylinder (r 4 cm, h 10 cm) and a torus handle on its +x side.

    Returns (mesh, is_handle (V,) bool, handle_centre_world (3,)). Both parts are subdivided so
    vertices are spread over the surface (edges at most 8 mm).
    """
    import trimesh

    cx, cy = center_xy
    body = trimesh.creation.cylinder(radius=0.04, height=0.10, sections=40)
    body.apply_translation([cx, cy, table_z + 0.05])
    body = body.subdivide_to_size(0.008)
    # Torus in the x-z plane (axis along y), centred just outside the body wall.
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])[:3, :3]
    handle_centre = np.array([cx + 0.062, cy, table_z + 0.055])
    T[:3, 3] = handle_centre
    handle = trimesh.creation.torus(0.028, 0.007, major_sections=40, minor_sections=12, transform=T)
    keep_outside = handle.vertices[:, 0] > cx + 0.036  # vertices hidden in the body are not handle surface
    mesh = trimesh.util.concatenate([body, handle])
    is_handle = np.concatenate([np.zeros(len(body.vertices), bool), keep_outside])
    return mesh, is_handle, handle_centre


def table_mesh(table_z: float = 0.0, size_m: float = 1.2):
    import trimesh

    box = trimesh.creation.box((size_m, size_m, 0.04))
    box.apply_translation([0.0, 0.0, table_z - 0.02])
    return box
