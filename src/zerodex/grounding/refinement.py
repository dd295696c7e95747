"""Collision-aware refinement: move a placement or terminal point to the nearest collision-free spot.

The manipulated object's mesh is put at the candidate (its anchor, by default the bottom centre of
its bounding box, at the point) and its penetration into the scene (the table's top plane and the
known objects' meshes) is measured; when it exceeds the tolerance, a local grid (+-4 cm, 2 cm step)
is searched, vertical moves first, then the rest nearest first, for the first collision-free spot.

Penetration: every mesh is treated as the union of its connected pieces, each replaced by its
convex hull (exact for the object library's convex pieces). A point's depth in a convex piece is
its distance to the nearest face plane when inside. The penetration of a placement is the largest
depth of any surface sample of the object in any obstacle piece, of any obstacle surface sample in
any object piece, and of the object below the table plane. This is a lower bound on the true
penetration depth of the union (a point deep in two overlapping pieces counts the deeper one).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np
import trimesh

from zerodex.grounding.errors import NoCollisionFreePlacementError, RefinementError

Anchor = Literal["bottom_centre", "origin"]

DEFAULT_HALF_EXTENT_M = 0.04
DEFAULT_STEP_M = 0.02
#: A placement is collision free when its penetration is at most this (metres).
DEFAULT_TOLERANCE_M = 0.001
DEFAULT_SAMPLES = 1500


@dataclass(frozen=True, eq=False)
class ConvexPieces:
    """A mesh as convex pieces: per piece the outward face planes and bounds, plus surface samples.

    planes: tuple of (F_i, 4) arrays [n_x, n_y, n_z, d], a point p is inside when n.p + d <= 0 for all.
    bounds: (P, 2, 3) per-piece axis-aligned bounds. samples: (S, 3) surface points (the mesh's
    vertices and seeded area-weighted samples). approximated: True when a piece was not convex and
    its hull stands in for it.
    """

    planes: tuple[np.ndarray, ...]
    bounds: np.ndarray
    samples: np.ndarray
    approximated: bool

    @staticmethod
    def from_mesh(mesh: trimesh.Trimesh, n_samples: int = DEFAULT_SAMPLES, seed: int = 0, name: str = "mesh") -> "ConvexPieces":
        if mesh is None or len(mesh.faces) == 0:
            raise RefinementError(f"{name}: mesh has no faces")
        base = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), process=False)
        verts, faces, labels = _pieces_of(base)
        face_label = labels[faces[:, 0]]
        planes, bounds, approximated = [], [], False
        for comp in range(int(labels.max()) + 1):
            pv = verts[labels == comp]
            if pv.shape[0] < 4:
                continue
            try:
                hull = trimesh.convex.convex_hull(pv)
            except Exception as exc:  # qhull fails on flat or degenerate pieces
                raise RefinementError(f"{name}: a piece's convex hull failed ({exc}); is the piece flat?") from None
            if hull.volume <= 1e-12:
                continue
            tri = verts[faces[face_label == comp]]
            volume = abs(float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0)
            if volume < hull.volume * (1 - 1e-3):
                approximated = True
            normals = np.asarray(hull.face_normals)
            offsets = -np.einsum("ij,ij->i", normals, np.asarray(hull.triangles)[:, 0, :])
            planes.append(np.concatenate([normals, offsets[:, None]], axis=1))
            bounds.append(np.asarray(hull.bounds))
        if not planes:
            raise RefinementError(f"{name}: no piece with volume (every piece is flat or has under 4 vertices)")
        samples, _ = trimesh.sample.sample_surface(base, int(n_samples), seed=seed)
        pts = np.vstack([base.vertices, samples])
        return ConvexPieces(tuple(planes), np.stack(bounds), pts, approximated)

    def depth_of(self, points: np.ndarray) -> np.ndarray:
        """(N,) penetration depth of (N, 3) points into the deepest piece (0 outside every piece)."""
        depth = np.zeros(points.shape[0])
        for planes, (lo, hi) in zip(self.planes, self.bounds):
            near = np.all((points >= lo) & (points <= hi), axis=1)
            if not np.any(near):
                continue
            idx = np.flatnonzero(near)
            s = points[idx] @ planes[:, :3].T + planes[:, 3]
            d = np.maximum(0.0, -np.max(s, axis=1))
            depth[idx] = np.maximum(depth[idx], d)
        return depth


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A known scene object (never the manipulated one): a name and its mesh in the world frame."""

    name: str
    mesh_world: trimesh.Trimesh
    n_samples: int = DEFAULT_SAMPLES
    pieces: ConvexPieces = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pieces", ConvexPieces.from_mesh(self.mesh_world, self.n_samples, 0, f"obstacle '{self.name}'"))


@dataclass(frozen=True, eq=False)
class SceneGeometry:
    """What the object may not penetrate: a table top and known obstacles, all in the world frame.

    table_height_m: z of the table's top plane (solid below), or None for no table.
    table_bounds_xy: ((x_min, y_min), (x_max, y_max)) of the table top; None: unbounded.
    """

    obstacles: tuple[Obstacle, ...] = ()
    table_height_m: float | None = None
    table_bounds_xy: tuple[tuple[float, float], tuple[float, float]] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names) or "table" in names:
            raise RefinementError(f"obstacle names must be unique and not 'table', got {names}")
        if self.table_height_m is not None and not np.isfinite(self.table_height_m):
            raise RefinementError(f"table_height_m must be finite, got {self.table_height_m}")


@dataclass(frozen=True, eq=False)
class PlacedShape:
    """The manipulated object's mesh prepared for placement tests.

    The mesh is taken in its placed orientation (rotation applied, any position). `anchor_local`
    is the point of the mesh that is put at a candidate position: "bottom_centre" (centre of the
    axis-aligned bounding box in x and y, its lowest z) or "origin" (the mesh frame's origin).
    """

    pieces: ConvexPieces
    anchor_local: np.ndarray
    anchor: str

    @staticmethod
    def from_mesh(mesh: trimesh.Trimesh, anchor: Anchor = "bottom_centre", n_samples: int = DEFAULT_SAMPLES, seed: int = 0) -> "PlacedShape":
        if anchor not in ("bottom_centre", "origin"):
            raise RefinementError(f"anchor must be 'bottom_centre' or 'origin', got {anchor!r}")
        pieces = ConvexPieces.from_mesh(mesh, n_samples, seed, "manipulated object")
        if anchor == "origin":
            local = np.zeros(3)
        else:
            lo, hi = np.asarray(mesh.bounds)
            local = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        return PlacedShape(pieces, local, anchor)


@dataclass(frozen=True)
class Penetration:
    """Penetration of the object at one position: the maximum and the deepest contact's name."""

    max_m: float
    deepest: str | None
    per_obstacle_m: tuple[tuple[str, float], ...]


@dataclass(frozen=True, eq=False)
class Refinement:
    """Outcome of refinement: the collision-free point and how it moved.

    point_world: (3,) refined position; candidate_world: (3,) the input; move_m: (3,) their difference.
    penetration_before_m / penetration_after_m: at the candidate and at the refined point.
    positions_tested: how many grid positions were measured before success.
    """

    point_world: np.ndarray
    candidate_world: np.ndarray
    move_m: np.ndarray
    penetration_before_m: float
    penetration_after_m: float
    positions_tested: int
    anchor: str

    @property
    def moved(self) -> bool:
        return bool(np.any(self.move_m != 0.0))


def grid_offsets(half_extent_m: float = DEFAULT_HALF_EXTENT_M, step_m: float = DEFAULT_STEP_M) -> np.ndarray:
    """(K, 3) search offsets in the order tried: zero, pure vertical moves, then all others.

    Vertical moves go by |dz|, up before down. The others go by length, then upward before
    downward (larger dz first), then by dx, then by dy. 4 cm and 2 cm give 125 offsets.
    """
    if not (step_m > 0 and half_extent_m >= 0 and np.isfinite(step_m) and np.isfinite(half_extent_m)):
        raise RefinementError(f"grid needs step_m > 0 and half_extent_m >= 0, got {step_m}, {half_extent_m}")
    k = int(np.floor(half_extent_m / step_m + 1e-9))
    ticks = np.arange(-k, k + 1) * step_m
    grid = np.array(np.meshgrid(ticks, ticks, ticks, indexing="ij")).reshape(3, -1).T
    vertical = (grid[:, 0] == 0) & (grid[:, 1] == 0)
    norms = np.round(np.linalg.norm(grid, axis=1), 12)
    order = sorted(
        range(grid.shape[0]),
        key=lambda i: (not vertical[i], norms[i], -grid[i, 2], grid[i, 0], grid[i, 1]),
    )
    return grid[order]


def penetration(shape: PlacedShape, position_world: np.ndarray, scene: SceneGeometry) -> Penetration:
    """Penetration of `shape` with its anchor at (3,) `position_world` into `scene` (module docstring)."""
    pos = _as_point(position_world, "position_world")
    shift = pos - shape.anchor_local
    pts = shape.pieces.samples + shift
    per: list[tuple[str, float]] = []
    if scene.table_height_m is not None:
        on = pts
        if scene.table_bounds_xy is not None:
            (x0, y0), (x1, y1) = scene.table_bounds_xy
            on = pts[(pts[:, 0] >= x0) & (pts[:, 0] <= x1) & (pts[:, 1] >= y0) & (pts[:, 1] <= y1)]
        depth = float(np.max(scene.table_height_m - on[:, 2])) if on.shape[0] else 0.0
        per.append(("table", max(0.0, depth)))
    obj_lo = shape.pieces.bounds[:, 0].min(axis=0) + shift
    obj_hi = shape.pieces.bounds[:, 1].max(axis=0) + shift
    for obstacle in scene.obstacles:
        op = obstacle.pieces
        lo, hi = op.bounds[:, 0].min(axis=0), op.bounds[:, 1].max(axis=0)
        if np.any(obj_hi < lo) or np.any(hi < obj_lo):
            per.append((obstacle.name, 0.0))
            continue
        into_obstacle = op.depth_of(pts)
        into_object = shape.pieces.depth_of(op.samples - shift)
        per.append((obstacle.name, float(max(into_obstacle.max(initial=0.0), into_object.max(initial=0.0)))))
    if not per:
        return Penetration(0.0, None, ())
    name, worst = max(per, key=lambda p: p[1])
    return Penetration(worst, name if worst > 0 else None, tuple(per))


def max_penetration_m(
    object_mesh: trimesh.Trimesh,
    position_world: np.ndarray,
    scene: SceneGeometry,
    anchor: Anchor = "bottom_centre",
) -> float:
    """Maximum penetration depth (metres) of the object placed with its anchor at (3,) `position_world`."""
    return penetration(PlacedShape.from_mesh(object_mesh, anchor), position_world, scene).max_m


def refine_placement(
    object_mesh: trimesh.Trimesh | PlacedShape,
    candidate_world: np.ndarray,
    scene: SceneGeometry,
    anchor: Anchor = "bottom_centre",
    half_extent_m: float = DEFAULT_HALF_EXTENT_M,
    step_m: float = DEFAULT_STEP_M,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
) -> Refinement:
    """The first collision-free position on the local grid around (3,) `candidate_world`.

    Positions are tried in `grid_offsets` order; one whose penetration is at most `tolerance_m`
    is returned. Raises NoCollisionFreePlacementError naming the least penetrating position.
    """
    shape = object_mesh if isinstance(object_mesh, PlacedShape) else PlacedShape.from_mesh(object_mesh, anchor)
    cand = _as_point(candidate_world, "candidate_world")
    if not (tolerance_m >= 0):
        raise RefinementError(f"tolerance_m must be >= 0, got {tolerance_m}")
    offsets = grid_offsets(half_extent_m, step_m)
    before = penetration(shape, cand, scene)
    best: tuple[float, np.ndarray, Penetration] = (before.max_m, offsets[0], before)
    for k, offset in enumerate(offsets):
        pen = before if k == 0 else penetration(shape, cand + offset, scene)
        if pen.max_m <= tolerance_m:
            point = cand + offset
            return Refinement(
                point_world=_frozen(point),
                candidate_world=_frozen(cand),
                move_m=_frozen(offset.copy()),
                penetration_before_m=before.max_m,
                penetration_after_m=pen.max_m,
                positions_tested=k + 1,
                anchor=shape.anchor,
            )
        if pen.max_m < best[0]:
            best = (pen.max_m, offset, pen)
    least, offset, pen = best
    raise NoCollisionFreePlacementError(
        f"refinement: no collision-free position within +-{half_extent_m * 100:.0f} cm (step "
        f"{step_m * 100:.0f} cm) of {np.round(cand, 4).tolist()}: {len(offsets)} positions tested, least "
        f"penetration {least * 1000:.1f} mm (into '{pen.deepest}') at move {np.round(offset, 3).tolist()} m; "
        f"tolerance {tolerance_m * 1000:.1f} mm"
    )


def _pieces_of(base: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, per-vertex piece label) of the mesh's pieces.

    The connected components of the mesh as given, when they are solids (at least 4 vertices:
    the object library concatenates its convex pieces this way); otherwise (a triangle soup) the
    components after merging duplicate vertices. Merging is the fallback only, because it fuses
    pieces that merely touch into one non-convex component whose hull would fill any cavity.
    """
    verts, faces = np.asarray(base.vertices), np.asarray(base.faces)
    labels = _vertex_components(len(verts), faces)
    sizes = np.bincount(labels)
    solid_faces = np.mean(sizes[labels[faces[:, 0]]] >= 4)
    if solid_faces > 0.99:
        return verts, faces, labels
    merged = trimesh.Trimesh(verts, faces, process=True)
    verts, faces = np.asarray(merged.vertices), np.asarray(merged.faces)
    return verts, faces, _vertex_components(len(verts), faces)


def _vertex_components(n_vertices: int, faces: np.ndarray) -> np.ndarray:
    """(V,) connected-component label of each vertex, vertices joined by the faces' edges."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(graph, directed=False)
    return labels


def _as_point(value: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(value, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise RefinementError(f"{name} must be a finite (3,) point, got {value!r}")
    return p


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a
