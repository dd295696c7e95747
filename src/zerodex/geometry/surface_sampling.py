"""Area-weighted samples on a mesh's surface: points with the outward normals of their faces, and
spread subsets of points (farthest-point sampling).

One sampler for every layer: grounding votes dense samples of the object's surface into the
affordance region, and the grasp layer draws its region samples with the same function; the grasp
layer spreads its candidates and the motion layer groups an object's pieces with the same
farthest-point sampling.
"""

from __future__ import annotations

import numpy as np
import trimesh

from zerodex.geometry.errors import GeometryError


def sample_faces(mesh: trimesh.Trimesh, face_mask: np.ndarray | None, count: int,
                 seed: int | np.random.Generator = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw `count` points area-weighted on the selected faces (every face when `face_mask` is None).

    Returns (count, 3) points and (count, 3) unit face normals in the mesh's frame, and (count,) the
    index of each point's face. GeometryError when the selection has no area or `count` < 1."""
    faces_all = np.asarray(mesh.faces)
    if face_mask is None:
        mask = np.ones(len(faces_all), dtype=bool)
    else:
        mask = np.asarray(face_mask, dtype=bool)
        if mask.shape != (len(faces_all),):
            raise GeometryError(f"surface sampling: face mask of shape {mask.shape} for {len(faces_all)} faces")
    if count < 1:
        raise GeometryError(f"surface sampling: count must be at least 1, got {count}")
    faces = np.flatnonzero(mask)
    areas = np.asarray(mesh.area_faces)[faces]
    if len(faces) == 0 or not areas.sum() > 0:
        raise GeometryError("surface sampling: the selected faces have no area")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    pick = faces[rng.choice(len(faces), size=count, p=areas / areas.sum())]
    tri = np.asarray(mesh.triangles)[pick]
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    p = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    n = np.asarray(mesh.face_normals)[pick]
    return p, n, pick


def farthest_point_indices(points: np.ndarray, k: int, rng: np.random.Generator | None = None,
                           start: int | None = None) -> np.ndarray:
    """Indices of `k` of the (N, D) points spread by farthest-point sampling: from `start` when
    given, else from a point `rng` draws."""
    if start is None:
        if rng is None:
            raise GeometryError("farthest_point_indices: give rng or start")
        start = int(rng.integers(len(points)))
    idx = [int(start)]
    dist = np.linalg.norm(points - points[idx[0]], axis=1)
    for _ in range(1, k):
        i = int(np.argmax(dist))
        idx.append(i)
        dist = np.minimum(dist, np.linalg.norm(points - points[i], axis=1))
    return np.array(idx)
