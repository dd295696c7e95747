"""A toy world for the simulated VLM's tests: parts are world-space discs drawn painter-style.

Each part is a disc of a world radius facing the camera; discs are rasterized far to near so
nearer parts hide farther ones, which gives real, view-dependent occlusion without MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.sim.sim_vlm.seed_key import SeedKey
from zerodex.sim.sim_vlm.truth import (
    LabelledView,
    ObjectSurfaces,
    SimTruth,
    SurfaceTruth,
    TaskTruth,
)


@dataclass(frozen=True)
class ToyPart:
    object_name: str
    category: str
    part_name: str
    label: int
    centre_world: tuple[float, float, float]
    radius_m: float


GRASP = np.array([0.06, 0.0, 0.06])
#: Direction from mug_0's grasp part towards the camera that sees it only behind the box.
OCCLUDED_DIR = np.array([0.0, -0.6, 0.8])

TOY_PARTS = (
    ToyPart("mug_0", "mug", "grasp", 1, tuple(GRASP), 0.02),
    ToyPart("mug_0", "mug", "body", 2, (0.0, 0.0, 0.05), 0.04),
    ToyPart("mug_1", "mug", "grasp", 3, (0.36, 0.25, 0.06), 0.02),
    ToyPart("mug_1", "mug", "body", 4, (0.30, 0.25, 0.05), 0.04),
    ToyPart("box_0", "box", "body", 5, tuple(GRASP + 0.25 * OCCLUDED_DIR), 0.05),
    ToyPart("tray_0", "tray", "support", 6, (-0.25, 0.20, 0.01), 0.06),
)


def make_camera(name: str, eye: np.ndarray, target: np.ndarray, width: int = 640, height: int = 480) -> Camera:
    K = intrinsics_from_vertical_fov(width, height, np.deg2rad(55.0))
    return Camera(name, K, width, height, T_world_cam_look_at(eye, target))


def toy_cameras(width: int = 640, height: int = 480) -> tuple[Camera, ...]:
    return (
        make_camera("front", np.array([0.05, 0.9, 0.6]), np.array([0.05, 0.1, 0.05]), width, height),
        make_camera("occluded", GRASP + 0.8 * OCCLUDED_DIR, GRASP, width, height),
        make_camera("left", np.array([-0.8, 0.1, 0.5]), np.array([0.0, 0.1, 0.05]), width, height),
    )


def render_discs(camera: Camera, parts: tuple[ToyPart, ...]) -> tuple[np.ndarray, dict[int, float]]:
    """(H, W) int32 label map and, per label, the visible fraction of its full (unclipped) disc."""
    labels = np.zeros((camera.height, camera.width), dtype=np.int32)
    vv, uu = np.mgrid[0 : camera.height, 0 : camera.width]
    full_px: dict[int, float] = {}
    drawn: list[tuple[float, ToyPart, np.ndarray | None]] = []
    f = camera.K[0, 0]
    for part in parts:
        proj = camera.project(np.array([part.centre_world]))
        depth = float(proj.depth_m[0])
        if depth <= 0:
            full_px[part.label] = 1.0
            drawn.append((depth, part, None))
            continue
        r_px = f * part.radius_m / depth
        full_px[part.label] = max(np.pi * r_px * r_px, 1.0)
        u, v = proj.uv_px[0]
        drawn.append((depth, part, (uu - u) ** 2 + (vv - v) ** 2 <= r_px * r_px))
    for depth, part, disc in sorted(drawn, key=lambda t: -t[0]):
        if disc is not None:
            labels[disc] = part.label
    fractions = {p.label: min(1.0, float(np.count_nonzero(labels == p.label)) / full_px[p.label]) for p in parts}
    return labels, fractions


def build_truth(
    cameras: tuple[Camera, ...], parts: tuple[ToyPart, ...] = TOY_PARTS, task: TaskTruth | None = None
) -> SimTruth:
    views = []
    fractions: dict[str, dict[int, float]] = {}
    for cam in cameras:
        labels, frac = render_discs(cam, parts)
        views.append(LabelledView(cam, labels))
        fractions[cam.name] = frac
    objects: dict[str, ObjectSurfaces] = {}
    for obj_name in dict.fromkeys(p.object_name for p in parts):
        obj_parts = [p for p in parts if p.object_name == obj_name]
        surfaces = {
            p.part_name: SurfaceTruth(
                obj_name, p.part_name, (p.label,), np.array(p.centre_world), {c: fractions[c][p.label] for c in fractions}
            )
            for p in obj_parts
        }
        weights = np.array([p.radius_m**2 for p in obj_parts])
        centre = np.average(np.array([p.centre_world for p in obj_parts]), axis=0, weights=weights)
        whole_frac = {c: float(np.average([fractions[c][p.label] for p in obj_parts], weights=weights)) for c in fractions}
        whole = SurfaceTruth(obj_name, None, tuple(p.label for p in obj_parts), centre, whole_frac)
        objects[obj_name] = ObjectSurfaces(obj_name, obj_parts[0].category, whole, surfaces)
    return SimTruth(tuple(views), objects, task, source="toy", seed_key=toy_seed_key(parts))


def toy_seed_key(parts: tuple[ToyPart, ...] = TOY_PARTS) -> SeedKey:
    """The toy's seed key: each object posed at its parts' mean centre, unrotated."""
    poses = {}
    for obj_name in dict.fromkeys(p.object_name for p in parts):
        T = np.eye(4)
        T[:3, 3] = np.mean([p.centre_world for p in parts if p.object_name == obj_name], axis=0)
        poses[obj_name] = T
    return SeedKey("toy", 0, poses)


PICK_TASK = TaskTruth(
    instruction="put the mug on the tray", mode="pick", target="mug_0", destination="tray_0", place_part="support"
)
