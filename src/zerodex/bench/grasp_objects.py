"""Library objects as grasp problems: a category's instance, its convex pieces, and its ground-truth
grasp part as the affordance region (a benchmark and debugging aid: the region comes from the
simulator's part labels, not from grounding).

The grasp layer may not import the simulator; this bench-side helper turns an `ObjectModel` of the
library into what `zerodex.grasp` takes: a `GraspObject` (its pieces' meshes; the mass estimated
from the volume and the default density, as the pipeline would) and region points with normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.grasp.region import DEFAULT_REGION_SAMPLES, sample_faces
from zerodex.grasp.scene import DEFAULT_DENSITY_KG_M3, GraspObject

#: What the region is, for every output that shows it.
GROUND_TRUTH_REGION_LABEL = "ground-truth grasp part (library labels, not grounded)"


@dataclass(frozen=True, eq=False)
class LibraryGraspProblem:
    """A library object to grasp: the grasp object, region points and normals (object frame), and the
    library's own facts (category, seed, true mass) for the record."""

    category: str
    seed: int
    object: GraspObject
    region_points_obj: np.ndarray
    region_normals_obj: np.ndarray
    true_mass_kg: float
    region_label: str = GROUND_TRUTH_REGION_LABEL


def library_grasp_problem(category: str, seed: int, region_samples: int = DEFAULT_REGION_SAMPLES,
                          density_kg_m3: float = DEFAULT_DENSITY_KG_M3) -> LibraryGraspProblem:
    """Build `category` with parameters drawn from `seed` and its grasp part as the region.

    Raises the library's `ObjectLibraryError` for an unknown category."""
    from zerodex.sim.objects import build_object

    model = build_object(category, category, rng=np.random.default_rng(seed))
    obj = GraspObject(category, tuple(piece.mesh_obj() for piece in model.pieces), density_kg_m3)
    grasp_pieces = set(model.piece_indices("grasp"))
    mesh = model.mesh_obj()
    on_grasp = np.isin(mesh.face_attributes["piece_index"], sorted(grasp_pieces))
    # twice the samples, then drop those buried inside another piece (a grasp band's end caps
    # inside a stacked body, say): the region is the outer surface of the grasp part
    p, n = sample_faces(mesh, on_grasp, 2 * region_samples, seed)
    outside = np.ones(len(p), dtype=bool)
    for i, piece in enumerate(obj.hulls_obj):
        outside &= ~_inside_convex(piece, p, BURIED_DEPTH_M)
    p, n = p[outside][:region_samples], n[outside][:region_samples]
    return LibraryGraspProblem(category, seed, obj, p, n, float(model.mass_kg))


#: A region sample deeper than this inside any piece's hull is buried, not on the surface (m).
BURIED_DEPTH_M = 0.0005


def _inside_convex(hull, points: np.ndarray, depth_m: float) -> np.ndarray:
    """(N,) bool: points more than `depth_m` inside a convex hull (behind every face plane)."""
    normals = np.asarray(hull.face_normals)
    offsets = np.einsum("fi,fi->f", normals, np.asarray(hull.triangles)[:, 0])
    return np.all(points @ normals.T - offsets < -depth_m, axis=1)


def graspable_categories() -> list[str]:
    """The library categories an RH56 may pick: movable (not fixed in the scene by default) and with
    a grasp part (every category has one by the library's rules; stove and trash_bin are fixed)."""
    from zerodex.sim.objects import build_object, list_categories

    out = []
    for c in list_categories():
        model = build_object(c, c, rng=np.random.default_rng(0))
        if not model.fixed_by_default and len(model.piece_indices("grasp")):
            out.append(c)
    return out
