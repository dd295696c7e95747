"""Mesh-aware keypoints: a point that should lie on a known object, estimated as the point of that
object's shape that best explains the views' answers, with the free triangulation kept as a check.

The views' answers (pixels, the VLM's choice of part) give a likelihood over 3D points: a robust
(truncated quadratic) reprojection cost summed over the answering views. Near the free point it is
sharp across the rays and flat along them (the depth a few views pin down poorly). The known
object's mesh and pose (nothing else: not its category, not a library's layout of parts) give a
prior: the point lies in the object's solid (`prior="solid"`, for targets such as a part's centre)
or on its surface (`prior="surface"`). The estimate is the posterior mean of the likelihood times
that prior, integrated on a grid aligned with the likelihood's axes around the free point; the
object is the known object with the largest posterior mass among those whose solid is near the
free point. Everything is computed in the world frame from `KnownObject.mesh_world()`, so the
result does not depend on the frame a mesh is expressed in.

Checks (else the free point stands, with the reason): the free point lies within
`max_free_distance_m` of some object; the object's solid overlaps the likelihood; the estimate
is at most `max_shift_m` from the free point and explains (reprojects within epsilon) at least
as many views as the free point.

Targets that are not on a surface (a loop handle's centre, an opening's centre, the mean of
scattered pieces) must not use it: `MeshAwareConfig.labels` names the keypoint labels it applies
to and `label_priors` each one's prior, chosen from the grounding benchmark's per-label
measurements on tuning seeds (docs/grounding.md, "Mesh-aware keypoints"): the surface prior for
GRASP and FUNCTIONAL_TIP (movable objects only) and WAYPOINT; APPLY_ACTION keeps the free point.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import trimesh

from zerodex.geometry.rig import Rig
from zerodex.geometry.winding import points_inside_mesh
from zerodex.grounding.errors import GroundingError
from zerodex.known_objects import KnownObject

Prior = Literal["solid", "surface"]
#: The default rule, label -> prior, measured on the grounding benchmark's tuning seeds
#: (docs/grounding.md, "Mesh-aware keypoints"); labels not named keep the free point.
DEFAULT_LABEL_PRIORS: tuple[tuple[str, Prior], ...] = (("GRASP", "surface"), ("FUNCTIONAL_TIP", "surface"), ("WAYPOINT", "surface"))
#: Labels the mesh-aware estimate applies to by default.
DEFAULT_LABELS: tuple[str, ...] = tuple(label for label, _ in DEFAULT_LABEL_PRIORS)
#: Labels whose point lies on the object that is moved (grasped, or the tool's tip): only objects
#: that are not part of the static scene (`KnownObject.fixed`) are considered for them.
MOVABLE_LABELS: tuple[str, ...] = ("GRASP", "FUNCTIONAL_TIP")
#: Image diagonal (px) at which pixel quantities are stated (640x480).
REFERENCE_DIAGONAL_PX = 800.0


@dataclass(frozen=True)
class MeshAwareConfig:
    """Parameters of the mesh-aware estimate.

    labels: keypoint labels it applies to. label_priors: label -> "solid" or "surface" (module
    docstring); prior: the prior of a label not named there. movable_labels: labels for which
    only objects outside the static scene (not `fixed`) are considered.
    sigma_px, epsilon_px: the pointing noise assumed and the truncation / "explained" threshold,
    both stated at 640x480 and scaled with each image's diagonal. max_free_distance_m: the free
    point must be this close to an object's solid. max_shift_m: the estimate may move this far
    from the free point. max_surface_depth_m: the surface prior keeps the free point when it lies
    deeper than this inside the object's solid (a part's centre, not a point on its skin). extent_sigmas, min_extent_m, max_extent_m: the grid spans this many
    standard deviations of the linearised likelihood along each axis, clipped to these bounds.
    grid: samples along the two sharp axes and the flat one.
    """

    labels: tuple[str, ...] = DEFAULT_LABELS
    prior: Prior = "surface"
    label_priors: tuple[tuple[str, Prior], ...] = DEFAULT_LABEL_PRIORS
    movable_labels: tuple[str, ...] = MOVABLE_LABELS
    sigma_px: float = 8.0
    epsilon_px: float = 20.0
    max_free_distance_m: float = 0.03
    max_shift_m: float = 0.04
    max_surface_depth_m: float = 0.015
    extent_sigmas: float = 3.5
    min_extent_m: float = 0.005
    max_extent_m: float = 0.08
    grid: tuple[int, int, int] = (9, 9, 41)

    def __post_init__(self) -> None:
        for label, prior in ((None, self.prior), *self.label_priors):
            if prior not in ("solid", "surface"):
                where = "" if label is None else f" of {label}"
                raise GroundingError(f"mesh-aware prior{where} must be 'solid' or 'surface', got {prior!r}")
        for name in ("sigma_px", "epsilon_px", "max_free_distance_m", "max_shift_m", "max_surface_depth_m", "extent_sigmas", "min_extent_m", "max_extent_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise GroundingError(f"mesh-aware {name} must be a positive number, got {value}")
        if self.min_extent_m > self.max_extent_m:
            raise GroundingError(f"mesh-aware min_extent_m {self.min_extent_m} exceeds max_extent_m {self.max_extent_m}")
        if len(self.grid) != 3 or any(int(n) < 3 for n in self.grid):
            raise GroundingError(f"mesh-aware grid needs three sizes of at least 3, got {self.grid}")

    def applies_to(self, label: str) -> bool:
        return label in self.labels

    def prior_of(self, label: str) -> Prior:
        """The prior used for `label`."""
        return dict(self.label_priors).get(label, self.prior)

    def movable_only(self, label: str) -> bool:
        return label in self.movable_labels


@dataclass(frozen=True, eq=False)
class MeshAwarePoint:
    """The outcome of the mesh-aware estimate for one keypoint.

    point_world: (3,) the estimate, or None when it was not applied or was rejected (`reason`).
    free_point_world: (3,) the free triangulation it started from. object_name: the object whose
    shape was used. shift_m: distance from the free point. views_explained_free /
    views_explained: answering views reprojecting within epsilon at the free point / the estimate.
    """

    point_world: np.ndarray | None
    free_point_world: np.ndarray
    object_name: str | None
    shift_m: float | None
    views_explained_free: int
    views_explained: int
    reason: str

    @property
    def applied(self) -> bool:
        return self.point_world is not None

    @property
    def best_point_world(self) -> np.ndarray:
        """The estimate where it was applied, else the free point."""
        return self.free_point_world if self.point_world is None else self.point_world


def mesh_aware_point(
    rig: Rig,
    observations_px: Mapping[str, np.ndarray | None],
    free_point_world: np.ndarray,
    known_objects: Sequence[KnownObject],
    config: MeshAwareConfig | None = None,
    movable_only: bool = False,
) -> MeshAwarePoint:
    """The point of a known object that best explains the views (module docstring).

    observations_px: view name -> (2,) pixel (u, v) of the VLM's answer, or None (null answer).
    free_point_world: (3,) the free triangulation (or ray vote) of the same answers.
    movable_only: consider only objects that are not part of the static scene (`fixed`).
    """
    cfg = config or MeshAwareConfig()
    return mesh_aware_points(rig, observations_px, free_point_world, known_objects, cfg, (cfg.prior,), movable_only)[cfg.prior]


def mesh_aware_points(
    rig: Rig,
    observations_px: Mapping[str, np.ndarray | None],
    free_point_world: np.ndarray,
    known_objects: Sequence[KnownObject],
    config: MeshAwareConfig | None = None,
    priors: Sequence[Prior] = ("solid", "surface"),
    movable_only: bool = False,
) -> dict[str, MeshAwarePoint]:
    """`mesh_aware_point` under each of `priors` at once (one grid and likelihood for all)."""
    cfg = config or MeshAwareConfig()
    for prior in priors:
        if prior not in ("solid", "surface"):
            raise GroundingError(f"mesh-aware prior must be 'solid' or 'surface', got {prior!r}")
    free = np.asarray(free_point_world, dtype=np.float64).reshape(3)
    views = _Views.of(rig, observations_px, cfg)
    explained_free = int(views.explained(free[None, :])[0]) if views.count and np.all(np.isfinite(free)) else 0

    def keep(reason: str) -> dict[str, MeshAwarePoint]:
        return {p: MeshAwarePoint(None, free, None, None, explained_free, explained_free, reason) for p in priors}

    if not np.all(np.isfinite(free)):
        return keep("free point is not finite")
    if views.count < 1:
        return keep("no view answered")
    near = []
    for obj in known_objects:
        if movable_only and obj.fixed:
            continue
        solid = _solid_of(obj)
        if solid.distance_m(free, within_m=cfg.max_free_distance_m) <= cfg.max_free_distance_m:
            near.append((obj, solid))
    if not near:
        which = "movable known object" if movable_only else "known object"
        return keep(f"no {which} within {cfg.max_free_distance_m * 100:.0f} cm of the free point")
    grid_world = _grid_around(free, views, cfg)
    cost = views.cost(grid_world)
    weights = np.exp(-(cost - cost.min()))
    inside = [(obj, solid, solid.contains(grid_world)) for obj, solid in near]
    out: dict[str, MeshAwarePoint] = {}
    for prior in priors:
        best: tuple[float, KnownObject, np.ndarray] | None = None
        for obj, _solid, inside_obj in inside:
            mask = _prior_mask(inside_obj, cfg.grid, prior)
            mass = float(weights[mask].sum())
            if mass > 0 and (best is None or mass > best[0]):
                point = (weights[mask, None] * grid_world[mask]).sum(axis=0) / mass
                best = (mass, obj, point)
        if best is None:
            out[prior] = keep("no object's shape overlaps the views' likelihood")[prior]
            continue
        _, obj, point = best
        shift = float(np.linalg.norm(point - free))
        explained = int(views.explained(point[None, :])[0])
        depth = _solid_of(obj).depth_m(free) if prior == "surface" else 0.0
        if depth > cfg.max_surface_depth_m:
            reason = (f"kept: the free point lies {depth * 100:.1f} cm inside '{obj.name}' (surface prior limit "
                      f"{cfg.max_surface_depth_m * 100:.1f} cm): an interior target")
            out[prior] = MeshAwarePoint(None, free, obj.name, shift, explained_free, explained, reason)
        elif shift > cfg.max_shift_m:
            reason = f"rejected: {shift * 100:.1f} cm from the free point (limit {cfg.max_shift_m * 100:.0f} cm)"
            out[prior] = MeshAwarePoint(None, free, obj.name, shift, explained_free, explained, reason)
        elif explained < explained_free:
            reason = f"rejected: explains {explained} view(s), the free point {explained_free}"
            out[prior] = MeshAwarePoint(None, free, obj.name, shift, explained_free, explained, reason)
        else:
            out[prior] = MeshAwarePoint(point, free, obj.name, shift, explained_free, explained, "applied")
    return out


def observations_from_answers(rig: Rig, answers_yx_1000: Mapping[str, tuple[float, float] | None]) -> dict[str, np.ndarray | None]:
    """View -> (2,) pixel of each VLM answer ([y, x] in 0..1000), None kept."""
    out: dict[str, np.ndarray | None] = {}
    for view, yx in answers_yx_1000.items():
        out[view] = None if yx is None or view not in rig else rig[view].yx_1000_to_pixels(np.asarray(yx, dtype=np.float64).reshape(1, 2))[0]
    return out


def apply_to_keypoint(keypoint: Any, rig: Rig, known_objects: Sequence[KnownObject], config: MeshAwareConfig) -> Any:
    """A Grounder keypoint with the mesh-aware estimate as its point where the rule and the checks
    allow: `point_world` becomes the estimate, `free_point_world` keeps the free point, `mesh_aware`
    holds the outcome (also when it was rejected). Unchanged when the label is not in the rule or
    the keypoint has no point."""
    if keypoint.point_world is None or not config.applies_to(keypoint.target.label) or not known_objects:
        return keypoint
    label = keypoint.target.label
    obs = observations_from_answers(rig, keypoint.answers_yx_1000)
    outcome = mesh_aware_point(rig, obs, keypoint.point_world, known_objects, replace(config, prior=config.prior_of(label)),
                               movable_only=config.movable_only(label))
    return replace(keypoint, point_world=outcome.best_point_world, free_point_world=outcome.free_point_world, mesh_aware=outcome)


# ---------------------------------------------------------------------------- private
@dataclass(frozen=True, eq=False)
class _Views:
    """The answering views: cameras, observed pixels, per-view noise and truncation (scaled)."""

    cameras: tuple
    uv_px: np.ndarray  # (V, 2)
    sigma_px: np.ndarray  # (V,)
    epsilon_px: np.ndarray  # (V,)

    @staticmethod
    def of(rig: Rig, observations_px: Mapping[str, np.ndarray | None], cfg: MeshAwareConfig) -> _Views:
        cams, uvs = [], []
        for name in rig.names:
            uv = observations_px.get(name)
            if uv is None:
                continue
            uv = np.asarray(uv, dtype=np.float64).reshape(2)
            if np.all(np.isfinite(uv)):
                cams.append(rig[name])
                uvs.append(uv)
        scale = np.array([c.diagonal_px / REFERENCE_DIAGONAL_PX for c in cams])
        return _Views(tuple(cams), np.array(uvs).reshape(-1, 2), cfg.sigma_px * scale, cfg.epsilon_px * scale)

    @property
    def count(self) -> int:
        return len(self.cameras)

    def residuals_px(self, points_world: np.ndarray) -> np.ndarray:
        """(V, N) reprojection distance of each point in each view (inf behind a camera)."""
        out = np.empty((self.count, len(points_world)))
        for i, cam in enumerate(self.cameras):
            proj = cam.project(points_world)
            r = np.linalg.norm(proj.uv_px - self.uv_px[i], axis=1)
            out[i] = np.where(proj.in_front, r, np.inf)
        return out

    def cost(self, points_world: np.ndarray) -> np.ndarray:
        """(N,) robust negative log-likelihood: 0.5 * sum over views of min(r, eps)^2 / sigma^2."""
        r = np.minimum(self.residuals_px(points_world), self.epsilon_px[:, None])
        return 0.5 * np.sum((r / self.sigma_px[:, None]) ** 2, axis=0)

    def explained(self, points_world: np.ndarray) -> np.ndarray:
        """(N,) number of views reprojecting within epsilon."""
        return np.sum(self.residuals_px(points_world) <= self.epsilon_px[:, None], axis=0)

    def information(self, point_world: np.ndarray) -> np.ndarray:
        """3x3 Fisher information of the inlier views at a point (numerical Jacobians)."""
        h = 1e-5
        inlier = self.residuals_px(point_world[None, :])[:, 0] <= self.epsilon_px
        if int(inlier.sum()) < 2:
            inlier = np.ones(self.count, dtype=bool)
        info = np.zeros((3, 3))
        for i, cam in enumerate(self.cameras):
            if not inlier[i]:
                continue
            pts = point_world[None, :] + np.vstack([np.zeros(3), h * np.eye(3)])
            uv = cam.project(pts).uv_px
            if not np.all(np.isfinite(uv)):
                continue
            J = (uv[1:] - uv[0]).T / h  # (2, 3)
            info += J.T @ J / self.sigma_px[i] ** 2
        return info


def _grid_around(free_world: np.ndarray, views: _Views, cfg: MeshAwareConfig) -> np.ndarray:
    """(N, 3) grid points around the free point, along the linearised likelihood's axes (flat axis
    last), spanning extent_sigmas standard deviations clipped to [min_extent, max_extent]."""
    info = views.information(free_world) + np.eye(3) / cfg.max_extent_m**2
    evals, evecs = np.linalg.eigh(info)  # ascending information: the flat axis first
    order = evals.argsort()[::-1]  # sharp, sharp, flat
    evals, evecs = evals[order], evecs[:, order]
    extents = np.clip(cfg.extent_sigmas / np.sqrt(evals), cfg.min_extent_m, cfg.max_extent_m)
    axes = [np.linspace(-e, e, int(n)) for e, n in zip(extents, cfg.grid)]
    a, b, c = np.meshgrid(*axes, indexing="ij")
    local = np.stack([a.ravel(), b.ravel(), c.ravel()], axis=1)
    return free_world + local @ evecs.T


@dataclass(frozen=True, eq=False)
class _Solid:
    """A known object's solid in the world frame: the union of its mesh's closed components
    (a component that is not closed stands in by its convex hull)."""

    name: str
    components: tuple[trimesh.Trimesh, ...]
    surface: trimesh.Trimesh

    @staticmethod
    def of(obj: KnownObject) -> _Solid:
        mesh = obj.mesh_world()
        merged = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=True)
        parts = []
        for comp in _components(merged):
            if len(comp.faces) < 4:
                continue
            parts.append(comp if comp.is_watertight else comp.convex_hull)
        return _Solid(obj.name, tuple(parts), merged)

    def contains(self, points_world: np.ndarray) -> np.ndarray:
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        inside = np.zeros(len(pts), dtype=bool)
        for comp in self.components:
            lo, hi = comp.bounds
            box = np.all((pts >= lo - 1e-9) & (pts <= hi + 1e-9), axis=1) & ~inside
            if np.any(box):
                idx = np.flatnonzero(box)
                inside[idx[points_inside_mesh(comp.vertices, comp.faces, pts[idx])]] = True
        return inside

    def depth_m(self, point_world: np.ndarray) -> float:
        """How deep a point lies inside the solid: its distance to the surface when inside, else 0."""
        if not self.components or not self.contains(point_world[None, :])[0]:
            return 0.0
        _, dist, _ = trimesh.proximity.closest_point(self.surface, point_world[None, :])
        return float(dist[0])

    def distance_m(self, point_world: np.ndarray, within_m: float = np.inf) -> float:
        """Distance from a point to the solid (0 inside); a lower bound (the distance to the
        bounding box) when that already exceeds `within_m`."""
        if not self.components:
            return float("inf")
        lo, hi = self.surface.bounds
        box_m = float(np.linalg.norm(np.maximum(0.0, np.maximum(lo - point_world, point_world - hi))))
        if box_m > within_m:
            return box_m
        if self.contains(point_world[None, :])[0]:
            return 0.0
        _, dist, _ = trimesh.proximity.closest_point(self.surface, point_world[None, :])
        return float(dist[0])



def _prior_mask(inside: np.ndarray, grid: tuple[int, int, int], prior: Prior) -> np.ndarray:
    """(N,) the grid points the prior allows, from the (N,) inside-the-solid mask: the inside
    points (solid), or the inside points next to an outside one along the flat axis, where the
    grid's lines along it cross the surface (surface)."""
    if prior == "solid":
        return inside
    cube = inside.reshape(tuple(int(n) for n in grid))
    edge = np.zeros_like(cube)
    edge[:, :, 1:] |= cube[:, :, 1:] & ~cube[:, :, :-1]
    edge[:, :, :-1] |= cube[:, :, :-1] & ~cube[:, :, 1:]
    return edge.ravel()


#: The solids already built, per known object (an object is frozen; its pose and mesh are checked
#: again on every use, so a cached solid is never stale).
_SOLIDS: weakref.WeakKeyDictionary[KnownObject, tuple[tuple[int, int, bytes], _Solid]] = weakref.WeakKeyDictionary()


def _solid_of(obj: KnownObject) -> _Solid:
    """`_Solid.of(obj)`, built once per object (building one costs tens of milliseconds: the
    components, their convex hulls, the surface's search tree)."""
    mesh = obj.mesh_obj
    key = (id(mesh), hash(mesh), np.asarray(obj.T_world_obj, dtype=np.float64).tobytes())
    hit = _SOLIDS.get(obj)
    if hit is not None and hit[0] == key:
        return hit[1]
    solid = _Solid.of(obj)
    _SOLIDS[obj] = (key, solid)
    return solid


def _components(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """The mesh's face-connected components (vertices shared through faces), each a Trimesh."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(mesh.faces, dtype=np.int64)
    n = len(mesh.vertices)
    if len(faces) == 0:
        return []
    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, vertex_label = connected_components(graph, directed=False)
    face_label = vertex_label[faces[:, 0]]
    out = []
    for label in np.unique(face_label):
        sub = faces[face_label == label]
        used, inverse = np.unique(sub.ravel(), return_inverse=True)
        out.append(trimesh.Trimesh(np.asarray(mesh.vertices)[used], inverse.reshape(-1, 3), process=False))
    return out
