"""Inside-a-closed-mesh test by the generalized winding number: exact for closed meshes, robust
near the surface, and deterministic (no random ray directions, unlike ray-parity tests)."""

from __future__ import annotations

import numpy as np

from zerodex.geometry.errors import GeometryError

#: Point-face pairs evaluated per chunk (bounds the temporary arrays to a few tens of MB).
CHUNK_PAIRS = 1_000_000


def winding_numbers(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) winding number of each of the (N, 3) `points` with respect to the triangle mesh
    ((V, 3) `vertices`, (F, 3) int `faces`): the summed signed solid angle of its triangles over
    4 pi (Van Oosterom and Strackee's formula). About 1 inside a closed, outward-oriented mesh,
    0 outside, -1 inside an inward-oriented one."""
    verts = np.asarray(vertices, dtype=np.float64)
    tris = np.asarray(faces)
    pts = np.asarray(points, dtype=np.float64)
    if verts.ndim != 2 or verts.shape[1] != 3 or not np.all(np.isfinite(verts)):
        raise GeometryError(f"winding number: vertices must be a finite (V, 3) array, got shape {verts.shape}")
    if tris.ndim != 2 or tris.shape[1] != 3 or (tris.size and (tris.min() < 0 or tris.max() >= len(verts))):
        raise GeometryError(f"winding number: faces must be (F, 3) indices into {len(verts)} vertices, got shape {tris.shape}")
    pts = pts.reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        raise GeometryError("winding number: points must be finite")
    corners = verts[tris]  # (F, 3, 3)
    out = np.zeros(len(pts))
    step = max(1, CHUNK_PAIRS // max(1, len(tris)))
    for start in range(0, len(pts), step):
        p = pts[start : start + step]
        rel = corners[None, :, :, :] - p[:, None, None, :]  # (n, F, 3, 3)
        a, b, c = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        numerator = np.einsum("nfi,nfi->nf", a, np.cross(b, c))
        denominator = (
            la * lb * lc
            + np.einsum("nfi,nfi->nf", a, b) * lc
            + np.einsum("nfi,nfi->nf", a, c) * lb
            + np.einsum("nfi,nfi->nf", b, c) * la
        )
        out[start : start + step] = np.arctan2(numerator, denominator).sum(axis=1) / (2.0 * np.pi)
    return out


def points_inside_mesh(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) bool: each point lies inside the closed triangle mesh (|winding number| > 1/2, so
    either face orientation works)."""
    return np.abs(winding_numbers(vertices, faces, points)) > 0.5
