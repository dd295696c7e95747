"""A 3D picture of grounded keypoints in the scene: the known meshes shaded, keypoints as markers.

Two panels, drawn with a painter's algorithm (no OpenGL needed): an oblique perspective view from
in front of and above the workspace, and a top-down orthographic view.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from zerodex.geometry.camera import Camera, T_world_cam_look_at, intrinsics_from_vertical_fov
from zerodex.known_objects import KnownObject

PANEL_W, PANEL_H = 640, 480
LIGHT_DIR_WORLD = np.array([0.3, -0.4, 0.87]) / np.linalg.norm([0.3, -0.4, 0.87])


def render_scene_picture(
    known_objects: Sequence[KnownObject],
    points_world: Sequence[tuple[str, np.ndarray, tuple[int, int, int]]],
    highlight_world: np.ndarray | None = None,
    title: str = "",
) -> np.ndarray:
    """(H, W, 3) uint8 RGB: perspective and top views of the meshes with `points_world` [(text, xyz, rgb)].

    `highlight_world` (K, 3): extra points (e.g. the affordance region) drawn small in green.
    """
    meshes = [(o, o.mesh_world()) for o in known_objects]
    movable = [m for o, m in meshes if not o.fixed] or [m for _, m in meshes]
    pts = [np.asarray(p, dtype=float) for _, p, _ in points_world]
    cloud = np.concatenate([m.vertices for m in movable] + ([np.stack(pts)] if pts else []), axis=0) if movable else np.zeros((1, 3))
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    centre = (lo + hi) / 2
    radius = max(0.15, float(np.linalg.norm(hi - lo)) / 2)
    K = intrinsics_from_vertical_fov(PANEL_W, PANEL_H, np.deg2rad(45))
    dist = radius / np.tan(np.deg2rad(20)) * 0.85
    eye = centre + dist * np.array([0.75, -0.45, 0.5]) / np.linalg.norm([0.75, -0.45, 0.5])
    persp = Camera("picture", K, PANEL_W, PANEL_H, T_world_cam_look_at(eye, centre))
    panel_a = _draw(
        meshes, points_world, highlight_world,
        lambda x: _project_persp(persp, x),
        lambda x: persp.transform_world_to_cam(x)[:, 2],
        lambda centres: centres - eye,
    )
    scale = 0.42 * min(PANEL_W, PANEL_H) / radius

    def top_project(x: np.ndarray) -> np.ndarray:
        return np.stack([PANEL_W / 2 + (x[:, 0] - centre[0]) * scale, PANEL_H / 2 - (x[:, 1] - centre[1]) * scale], axis=1)

    panel_b = _draw(meshes, points_world, highlight_world, top_project, lambda x: -x[:, 2], lambda c: np.tile([0.0, 0.0, -1.0], (len(c), 1)))
    cv2.putText(panel_a, "perspective", (8, PANEL_H - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (30, 30, 30), 1, cv2.LINE_AA)
    cv2.putText(panel_b, "top view (x right, y up)", (8, PANEL_H - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (30, 30, 30), 1, cv2.LINE_AA)
    picture = np.concatenate([panel_a, panel_b], axis=1)
    if title:
        header = np.full((30, picture.shape[1], 3), 245, np.uint8)
        cv2.putText(header, title, (8, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA)
        picture = np.concatenate([header, picture], axis=0)
    return picture


def _project_persp(cam: Camera, x: np.ndarray) -> np.ndarray:
    uv = cam.project(x).uv_px
    return np.nan_to_num(uv, nan=-1e4)


def _draw(meshes, points_world, highlight, project, depth_of, view_dirs) -> np.ndarray:
    """Painter's algorithm over back-face-culled triangles; `view_dirs(centres)` gives viewing rays."""
    img = np.full((PANEL_H, PANEL_W, 3), 250, np.uint8)
    polys = []
    for obj, mesh in meshes:
        base = np.array([190, 170, 140]) if obj.fixed else np.array([150, 160, 185])
        tris = mesh.vertices[mesh.faces]
        normals = mesh.face_normals
        shade = 0.45 + 0.55 * np.clip(normals @ LIGHT_DIR_WORLD, 0, 1)
        centres = tris.mean(axis=1)
        facing = np.einsum("ij,ij->i", normals, view_dirs(centres)) < 0
        depth = depth_of(centres)
        uv = project(tris.reshape(-1, 3)).reshape(-1, 3, 2)
        for k in np.flatnonzero(facing):
            polys.append((float(depth[k]), uv[k], tuple(int(c) for c in np.clip(base * shade[k], 0, 255))))
    polys.sort(key=lambda p: -p[0])
    for _, uv, colour in polys:
        if np.any(np.abs(uv) > 1e4):
            continue
        cv2.fillConvexPoly(img, np.round(uv * 4).astype(np.int32), colour, cv2.LINE_AA, shift=2)
    if highlight is not None and len(highlight):
        for u, v in project(np.asarray(highlight, dtype=float)):
            cv2.circle(img, (int(round(u)), int(round(v))), 2, (40, 200, 60), -1, cv2.LINE_AA)
    for text, p, colour in points_world:
        u, v = project(np.asarray(p, dtype=float).reshape(1, 3))[0]
        centre = (int(round(u)), int(round(v)))
        cv2.circle(img, centre, 7, (0, 0, 0), -1, cv2.LINE_AA)
        cv2.circle(img, centre, 5, colour, -1, cv2.LINE_AA)
        cv2.putText(img, text, (centre[0] + 9, centre[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 2, cv2.LINE_AA)
        cv2.putText(img, text, (centre[0] + 9, centre[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    return img
