"""What the grasp stage takes from grounding, and what motion takes from the grasp stage.

`grasp_problem` turns the grounded object (a known mesh at its estimated pose) and its voted
affordance region into the grasp generator's input in the object frame; when the region is
missing (a VLM that gave no boxes) it falls back to the mesh around the grounded grasp point, and
says so. `ranked_candidates` orders grasps for motion selection: validated passes first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from zerodex.execution.errors import ExecutionError
from zerodex.known_objects import KnownObject

#: Radius (m) of the fallback region around the grounded grasp point.
FALLBACK_REGION_RADIUS_M = 0.04
#: Surface samples of the fallback region and of a region given as a few mesh vertices.
REGION_SAMPLES = 2000


@dataclass(frozen=True, eq=False)
class GraspProblem:
    """The grasp generator's input: the object as convex pieces, the region (K, 3) points and
    (K, 3) outward unit normals in the object frame, and where the region came from
    (`affordance_region`, `grasp_point_neighbourhood` or `whole_object`)."""

    object: Any
    region_points_obj: np.ndarray
    region_normals_obj: np.ndarray
    region_source: str


def grasp_object_from_known(obj: KnownObject, density_kg_m3: float | None = None) -> Any:
    """A `grasp.GraspObject` of a known object: its mesh's connected pieces (each collides as its hull)."""
    from zerodex.grasp.scene import GraspObject

    parts = [p for p in obj.mesh_obj.split(only_watertight=False) if len(p.vertices) >= 4]
    if not parts:
        parts = [obj.mesh_obj]
    kwargs = {} if density_kg_m3 is None else {"density_kg_m3": density_kg_m3}
    return GraspObject(obj.name, tuple(parts), **kwargs)


def grasp_problem(grounding: Any, obj: KnownObject, seed: int = 0) -> GraspProblem:
    """The grasp input for `obj` from a `GroundingResult` (its affordance region, else its grasp point)."""
    T_obj_world = np.linalg.inv(obj.T_world_obj)
    mesh = obj.mesh_obj
    region = None
    if grounding.affordance is not None and grounding.affordance.region is not None \
            and grounding.affordance.object_name == obj.name:
        region = grounding.affordance.region
    if region is not None and len(region.points_world) >= 3:
        pts_obj = _to_obj(T_obj_world, np.asarray(region.points_world, dtype=np.float64))
        normals_world = getattr(region, "normals_world", None)
        if normals_world is not None and len(normals_world) == len(pts_obj):
            normals_obj = np.asarray(normals_world, dtype=np.float64) @ T_obj_world[:3, :3].T
        else:
            pts_obj, normals_obj = _surface_near(mesh, pts_obj)
        source = "affordance_region"
    else:
        kp = grounding.keypoint("GRASP")
        if kp is not None and kp.point_world is not None:
            centre_obj = _to_obj(T_obj_world, np.asarray(kp.point_world, dtype=np.float64)[None])[0]
            pts_obj, normals_obj = _samples(mesh, seed)
            keep = np.linalg.norm(pts_obj - centre_obj, axis=1) <= FALLBACK_REGION_RADIUS_M
            if keep.sum() >= 10:
                pts_obj, normals_obj, source = pts_obj[keep], normals_obj[keep], "grasp_point_neighbourhood"
            else:
                source = "whole_object"
        else:
            pts_obj, normals_obj = _samples(mesh, seed)
            source = "whole_object"
    normals_obj = normals_obj / np.maximum(np.linalg.norm(normals_obj, axis=1, keepdims=True), 1e-12)
    return GraspProblem(grasp_object_from_known(obj), pts_obj, normals_obj, source)


def ranked_candidates(generation: Any, limit: int) -> list[Any]:
    """Motion candidates from a grasp `GenerationResult`: grasps that passed validation first, then
    the unvalidated ones, each group by score; failed ones are left out. At most `limit`."""
    from zerodex.motion import candidate_from_grasp

    if limit < 1:
        raise ExecutionError(f"ranked_candidates: limit must be >= 1, got {limit}")
    passed = [g for g in generation.grasps if g.validation is not None and g.validation.passed]
    untested = [g for g in generation.grasps if g.validation is None]
    ordered = sorted(passed, key=lambda g: -g.score) + sorted(untested, key=lambda g: -g.score)
    out = []
    for i, g in enumerate(ordered[:limit]):
        c = candidate_from_grasp(g, label=f"{g.object_name}/{g.method}/{i}")
        # validated grasps outrank untested ones whatever their raw scores
        bonus = 1000.0 if g.validation is not None else 0.0
        out.append(type(c)(c.T_obj_palm, c.score + bonus, c.hand_closed_rad, c.hand_open_rad, c.label))
    return out


def _to_obj(T_obj_world: np.ndarray, points_world: np.ndarray) -> np.ndarray:
    return points_world @ T_obj_world[:3, :3].T + T_obj_world[:3, 3]


def _surface_near(mesh: trimesh.Trimesh, points_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    closest, _, face = trimesh.proximity.closest_point(mesh, points_obj)
    return np.asarray(closest), np.asarray(mesh.face_normals[face])


def _samples(mesh: trimesh.Trimesh, seed: int) -> tuple[np.ndarray, np.ndarray]:
    points, face = trimesh.sample.sample_surface(mesh, REGION_SAMPLES, seed=seed)
    return np.asarray(points), np.asarray(mesh.face_normals[face])
