"""Grasp quality from contacts: the Ferrari-Canny epsilon metric with linearised friction cones.

Each contact (a point on the object and the object's outward normal there) can push along the
inward normal with friction `mu`: its cone is linearised by `edges` unit forces on the cone's rim.
Each edge force f at p gives the wrench (f, (p - c) x f / size), c the object's centre and `size`
its half-extent (so that torques are in force units). The contacts are in force closure when the
origin lies strictly inside the convex hull of these wrenches; epsilon is then the radius of the
largest ball about the origin inside the hull (0 when not in force closure).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from zerodex.grasp.errors import GraspError

#: Friction coefficient the metric assumes (the issue's mu, the scene's tangential friction).
DEFAULT_MU = 0.6
CONE_EDGES = 6


def contact_wrenches(points_obj: np.ndarray, normals_obj: np.ndarray, centre_obj: np.ndarray, size_m: float,
                     mu: float = DEFAULT_MU, edges: int = CONE_EDGES) -> np.ndarray:
    """(N x edges, 6) primitive wrenches of N contacts (outward normals; forces push inwards)."""
    p = np.atleast_2d(np.asarray(points_obj, dtype=np.float64))
    n = np.atleast_2d(np.asarray(normals_obj, dtype=np.float64))
    if p.shape != n.shape or p.shape[1:] != (3,) or not (size_m > 0 and mu >= 0 and edges >= 3):
        raise GraspError(f"contact wrenches: points {p.shape}, normals {n.shape}, size {size_m}, mu {mu}, edges {edges}")
    out = []
    angles = np.linspace(0.0, 2.0 * np.pi, edges, endpoint=False)
    for pi, ni in zip(p, n):
        inward = -ni / np.linalg.norm(ni)
        t1 = np.cross(inward, [1.0, 0.0, 0.0] if abs(inward[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(inward, t1)
        f = inward + mu * (np.outer(np.cos(angles), t1) + np.outer(np.sin(angles), t2))
        f /= np.linalg.norm(f, axis=1, keepdims=True)
        out.append(np.hstack([f, np.cross(pi - centre_obj, f) / size_m]))
    return np.concatenate(out) if out else np.zeros((0, 6))


def epsilon_metric(points_obj: np.ndarray, normals_obj: np.ndarray, centre_obj: np.ndarray, size_m: float,
                   mu: float = DEFAULT_MU, edges: int = CONE_EDGES) -> float:
    """The epsilon metric of the contacts (0 when they are not in force closure or too few)."""
    W = contact_wrenches(points_obj, normals_obj, centre_obj, size_m, mu, edges)
    if len(W) < 7:
        return 0.0
    try:
        hull = ConvexHull(W)
    except QhullError:  # the wrenches span fewer than 6 dimensions: no closure
        return 0.0
    # facets: normal . x + offset <= 0 inside; the origin's distance to a facet is -offset
    dist = -hull.equations[:, -1]
    return float(dist.min()) if np.all(dist > 0) else 0.0
