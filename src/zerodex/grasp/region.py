"""The affordance region as dense surface samples: points with outward normals on the faces it covers.

A grounded region arrives as a set of mesh vertices (`grounding`'s vertex indices); on a coarse mesh
those are only a can's rims, and a grasp sampler needs the faces between them. `dense_region_samples`
draws area-weighted samples (a few thousand) on the faces of the region: a face belongs to the region
when all three of its vertices do (`faces_of_vertices`). `sample_faces` does the same for any face
selection (the library's ground-truth grasp part, say).
"""

from __future__ import annotations

import numpy as np
import trimesh

from zerodex.geometry import surface_sampling
from zerodex.geometry.errors import GeometryError
from zerodex.grasp.errors import GraspError

#: Samples drawn when the caller names no count.
DEFAULT_REGION_SAMPLES = 3000


def faces_of_vertices(mesh_obj: trimesh.Trimesh, vertex_indices: np.ndarray) -> np.ndarray:
    """(F,) bool: the faces whose three vertices are all among `vertex_indices`."""
    idx = np.asarray(vertex_indices, dtype=np.int64).ravel()
    nv = len(mesh_obj.vertices)
    if len(idx) and (idx.min() < 0 or idx.max() >= nv):
        raise GraspError(f"region: vertex indices must lie in 0..{nv - 1}, got {idx.min()}..{idx.max()}")
    member = np.zeros(nv, dtype=bool)
    member[idx] = True
    return np.all(member[np.asarray(mesh_obj.faces)], axis=1)


def sample_faces(mesh_obj: trimesh.Trimesh, face_mask: np.ndarray, count: int = DEFAULT_REGION_SAMPLES,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(count, 3) points and (count, 3) unit outward normals drawn area-weighted on the selected faces
    (object frame; `zerodex.geometry.surface_sampling.sample_faces`, the one copy grounding votes
    with too); GraspError when the selection has no area."""
    mask = np.asarray(face_mask, dtype=bool)
    if mask.shape != (len(mesh_obj.faces),):
        raise GraspError(f"region: face mask of shape {mask.shape} for {len(mesh_obj.faces)} faces")
    try:
        p, n, _ = surface_sampling.sample_faces(mesh_obj, mask, count, seed)
    except GeometryError as exc:
        if count < 1:
            raise GraspError(f"region: count must be at least 1, got {count}") from None
        raise GraspError(f"region: the selected faces have no area (no face has all its vertices in the region): {exc}") from None
    return p, n


def dense_region_samples(mesh_obj: trimesh.Trimesh, vertex_indices: np.ndarray, count: int = DEFAULT_REGION_SAMPLES,
                         seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Dense area-weighted samples of a vertex region: `sample_faces` on `faces_of_vertices`."""
    return sample_faces(mesh_obj, faces_of_vertices(mesh_obj, vertex_indices), count, seed)
