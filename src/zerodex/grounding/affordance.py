"""Affordance region: surface points of the manipulated object voted by multi-view box inclusion.

Each view's VLM box ([y1, x1, y2, x2] in 0..1000) of the contact region is mapped to pixels. A
point counts in a view only where that view has a box and sees the point (in the image, in front,
and not occluded); it joins the region when it falls inside the box in at least `tau` of those views.
The points voted are the mesh's vertices and, by default (`sampling="dense"`), a few thousand
area-weighted samples of its surface with their face normals: on a coarse mesh the vertices are only
a can's rims, and the dense samples cover the faces inside the boxes (the region the grasp stage
reads). `sampling="vertices"` keeps the vertices alone, for comparison.
Occlusion is tested against the view's depth image when one is given (a real rig's or the
renderer's), otherwise by a first-hit ray cast from the camera centre against the object and the
known scene meshes (trimesh with embree when available).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
import trimesh

from zerodex.geometry import surface_sampling
from zerodex.geometry.camera import Camera
from zerodex.grounding.errors import AffordanceError, EmptyAffordanceRegionError

DEFAULT_TAU = 0.65
#: A vertex must be seen by this many boxed views (or by all of them when fewer gave a box).
DEFAULT_MIN_VIEWS = 2
#: A vertex is occluded when something lies this much nearer the camera (metres, plus 1 % of range).
DEFAULT_OCCLUSION_TOLERANCE_M = 0.005
#: Area-weighted surface samples voted besides the vertices with `sampling="dense"`.
DEFAULT_DENSE_SAMPLES = 3000

Visibility = Literal["auto", "raycast", "depth"]
Sampling = Literal["dense", "vertices"]


@dataclass(frozen=True, eq=False)
class AffordanceView:
    """One view's answer: the camera, its box of the contact region, and optionally its depth image.

    box_yx_1000: (y1, x1, y2, x2) in 0..1000, or None where the VLM found the region not visible.
    depth_m: (H, W) float32 z-depth in metres (0 or NaN invalid), used for the occlusion test.
    """

    camera: Camera
    box_yx_1000: tuple[float, float, float, float] | None
    depth_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        name = self.camera.name
        if self.box_yx_1000 is not None:
            box = np.asarray(self.box_yx_1000, dtype=np.float64).reshape(-1)
            if box.shape != (4,) or not np.all(np.isfinite(box)):
                raise AffordanceError(f"view '{name}': box must be 4 finite numbers [y1, x1, y2, x2], got {self.box_yx_1000!r}")
            if np.any(box < -1e-6) or np.any(box > 1000 + 1e-6):
                raise AffordanceError(f"view '{name}': box {box.tolist()} is outside 0..1000")
            if box[2] <= box[0] or box[3] <= box[1]:
                raise AffordanceError(f"view '{name}': box {box.tolist()} has y2 <= y1 or x2 <= x1")
            object.__setattr__(self, "box_yx_1000", tuple(float(v) for v in box))
        if self.depth_m is not None:
            depth = np.asarray(self.depth_m)
            if depth.shape != (self.camera.height, self.camera.width):
                raise AffordanceError(
                    f"view '{name}': depth image is {depth.shape} but the camera is "
                    f"{self.camera.height}x{self.camera.width} (H x W)"
                )


@dataclass(frozen=True, eq=False)
class AffordanceRegion:
    """The voted region on the object mesh.

    vertex_indices: (K,) indices into the object mesh's vertices that joined; points_world: (K, 3)
        metres, those vertices (K may be 0 with dense sampling: a box inside a coarse can's rims).
    sampling: "dense" or "vertices". samples_world / sample_normals_world: (S, 3) the region's
        surface points and unit outward normals, world frame: the dense samples that joined
        ("dense"), or the joined vertices with their vertex normals ("vertices"). samples_obj /
        sample_normals_obj: the same in the object frame when the vote was given `T_world_obj`,
        else None. sample_faces: (S,) face index of each dense sample (-1 for vertices).
    centroid_world: (3,) area-weighted mean of the joined vertices (each weighs a third of its
        faces' area, so uneven tessellation does not bias it), the same with either sampling; the
        mean of the dense samples when no vertex joined.
    vote_fraction: (V,) per mesh vertex, inside-box count / seeing-view count; NaN where no boxed
        view saw the vertex. seen_count / inside_count: (V,) those two counts.
    views_used: names of the views that had a box; boxes_px: their (u_min, v_min, u_max, v_max).
    min_views: the seeing-view count a vertex needed; visibility: per used view, "depth" or "raycast".
    """

    vertex_indices: np.ndarray
    points_world: np.ndarray
    centroid_world: np.ndarray
    vote_fraction: np.ndarray
    seen_count: np.ndarray
    inside_count: np.ndarray
    views_used: tuple[str, ...]
    boxes_px: tuple[tuple[float, float, float, float], ...]
    tau: float
    min_views: int
    visibility: tuple[str, ...]
    sampling: Sampling = "vertices"
    samples_world: np.ndarray | None = None
    sample_normals_world: np.ndarray | None = None
    samples_obj: np.ndarray | None = None
    sample_normals_obj: np.ndarray | None = None
    sample_faces: np.ndarray | None = None


def box_yx_1000_to_pixels(camera: Camera, box_yx_1000: Sequence[float]) -> np.ndarray:
    """(4,) box [y1, x1, y2, x2] in 0..1000 -> (4,) pixel bounds (u_min, v_min, u_max, v_max)."""
    box = np.asarray(box_yx_1000, dtype=np.float64).reshape(2, 2)
    uv = camera.yx_1000_to_pixels(box)
    return np.array([uv[0, 0], uv[0, 1], uv[1, 0], uv[1, 1]])


def visible_points(
    camera: Camera,
    points_world: np.ndarray,
    scene: trimesh.Trimesh | None = None,
    depth_m: np.ndarray | None = None,
    tolerance_m: float = DEFAULT_OCCLUSION_TOLERANCE_M,
) -> np.ndarray:
    """(N,) bool: each of the (N, 3) surface points is in the image, in front, and not occluded.

    With `depth_m`, occluded means the depth image at the point's nearest pixel is valid and nearer
    than the point's z by more than the tolerance (`tolerance_m` + 1 % of z). Otherwise with `scene`
    (a mesh holding the point's own surface and every occluder), occluded means the first hit of
    the ray from the camera centre to the point is nearer than the point by more than the tolerance.
    With neither, only the image and in-front tests apply.
    """
    pts = np.asarray(points_world, dtype=np.float64)
    proj = camera.project(pts)
    visible = proj.in_image.copy()
    idx = np.flatnonzero(visible)
    if idx.size == 0:
        return visible
    if depth_m is not None:
        depth = np.asarray(depth_m, dtype=np.float64)
        cols = np.clip(np.rint(proj.uv_px[idx, 0]).astype(int), 0, camera.width - 1)
        rows = np.clip(np.rint(proj.uv_px[idx, 1]).astype(int), 0, camera.height - 1)
        d = depth[rows, cols]
        z = proj.depth_m[idx]
        valid = np.isfinite(d) & (d > 0)
        occluded = valid & (d < z - (tolerance_m + 0.01 * z))
        visible[idx[occluded]] = False
        return visible
    if scene is not None:
        origin = camera.center_world
        vec = pts[idx] - origin
        dist = np.linalg.norm(vec, axis=1)
        dirs = vec / dist[:, None]
        origins = np.broadcast_to(origin, dirs.shape).copy()
        _, ray_idx, hits = scene.ray.intersects_id(origins, dirs, return_locations=True, multiple_hits=False)
        first = np.full(idx.size, np.inf)
        if len(ray_idx):
            hit_dist = np.linalg.norm(hits - origin, axis=1)
            np.minimum.at(first, ray_idx, hit_dist)
        occluded = first < dist - (tolerance_m + 0.01 * proj.depth_m[idx])
        visible[idx[occluded]] = False
    return visible


def vote_affordance_region(
    object_mesh_world: trimesh.Trimesh,
    views: Sequence[AffordanceView],
    occluders: Sequence[trimesh.Trimesh] = (),
    tau: float = DEFAULT_TAU,
    min_views: int = DEFAULT_MIN_VIEWS,
    visibility: Visibility = "auto",
    tolerance_m: float = DEFAULT_OCCLUSION_TOLERANCE_M,
    sampling: Sampling = "dense",
    dense_samples: int = DEFAULT_DENSE_SAMPLES,
    seed: int = 0,
    T_world_obj: np.ndarray | None = None,
) -> AffordanceRegion:
    """Vote the object's mesh vertices (and dense surface samples) by box inclusion over the views
    (see the module docstring).

    object_mesh_world: the manipulated object's mesh in the world frame (its pose applied).
    occluders: other known scene meshes in the world frame (table, other objects) for the ray cast.
    visibility: "depth" uses each view's depth image (required), "raycast" the meshes, "auto" the
        depth image where a view has one and the ray cast elsewhere.
    sampling: "dense" also votes `dense_samples` area-weighted surface samples (drawn with `seed`),
        and the region's samples are those that joined; "vertices" votes the vertices only.
    T_world_obj: the object's pose; when given, the region's samples are also returned in the
        object frame (`samples_obj`, `sample_normals_obj`).
    A point needs at least min(`min_views`, number of boxed views) seeing views, so a point seen
    in one view only cannot join on that view's say when others could have checked it. Raises
    EmptyAffordanceRegionError when no point of the chosen sampling qualifies, with the reason
    (no_boxes, not_visible, boxes_miss_object, boxes_disagree).
    """
    if not 0.0 < tau <= 1.0:
        raise AffordanceError(f"tau must be in (0, 1], got {tau}")
    if min_views < 1:
        raise AffordanceError(f"min_views must be at least 1, got {min_views}")
    if visibility not in ("auto", "raycast", "depth"):
        raise AffordanceError(f"visibility must be 'auto', 'raycast' or 'depth', got {visibility!r}")
    if sampling not in ("dense", "vertices"):
        raise AffordanceError(f"sampling must be 'dense' or 'vertices', got {sampling!r}")
    if sampling == "dense" and dense_samples < 1:
        raise AffordanceError(f"dense_samples must be at least 1, got {dense_samples}")
    verts = np.asarray(object_mesh_world.vertices, dtype=np.float64)
    if verts.shape[0] == 0:
        raise AffordanceError("the object mesh has no vertices")
    names = [v.camera.name for v in views]
    if len(set(names)) != len(names):
        raise AffordanceError(f"each view may appear once, got {names}")

    n = verts.shape[0]
    if sampling == "dense":
        samples, sample_normals, faces = surface_sampling.sample_faces(object_mesh_world, None, dense_samples, seed)
        pts_all = np.concatenate([verts, samples])
    else:
        pts_all = verts
    boxed = [v for v in views if v.box_yx_1000 is not None]
    seen = np.zeros(len(pts_all), dtype=int)
    inside = np.zeros(len(pts_all), dtype=int)
    boxes_px = []
    methods = []
    scene: trimesh.Trimesh | None = None
    per_view_seen = []
    what = slice(n, None) if sampling == "dense" else slice(0, n)
    for view in boxed:
        use_depth = visibility == "depth" or (visibility == "auto" and view.depth_m is not None)
        if use_depth:
            if view.depth_m is None:
                raise AffordanceError(f"view '{view.camera.name}': visibility='depth' but the view has no depth image")
            vis = visible_points(view.camera, pts_all, depth_m=view.depth_m, tolerance_m=tolerance_m)
            methods.append("depth")
        else:
            if scene is None:
                scene = _scene_mesh(object_mesh_world, occluders)
            vis = visible_points(view.camera, pts_all, scene=scene, tolerance_m=tolerance_m)
            methods.append("raycast")
        box = box_yx_1000_to_pixels(view.camera, view.box_yx_1000)
        uv = view.camera.project(pts_all).uv_px
        with np.errstate(invalid="ignore"):
            in_box = (uv[:, 0] >= box[0]) & (uv[:, 0] <= box[2]) & (uv[:, 1] >= box[1]) & (uv[:, 1] <= box[3])
        seen += vis
        inside += vis & in_box
        boxes_px.append(tuple(float(b) for b in box))
        per_view_seen.append((view.camera.name, int(vis[what].sum()), int((vis & in_box)[what].sum())))

    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where(seen > 0, inside / np.maximum(seen, 1), np.nan)
    need = max(1, min(min_views, len(boxed)))
    member = (seen >= need) & (fraction >= tau - 1e-12)
    if not np.any(member[what]):
        raise _empty_region_error(views, boxed, seen[what], inside[what], fraction[what], per_view_seen, tau, need)

    idx = np.flatnonzero(member[:n])
    pts = verts[idx]
    if sampling == "dense":
        joined = np.flatnonzero(member[n:])
        region_pts, region_normals, region_faces = samples[joined], sample_normals[joined], faces[joined]
    else:
        region_pts = pts
        region_normals = np.asarray(object_mesh_world.vertex_normals, dtype=np.float64)[idx]
        region_faces = np.full(len(idx), -1)
    if idx.size:
        weights = _vertex_area_weights(object_mesh_world)[idx]
        if not np.all(np.isfinite(weights)) or weights.sum() <= 0:
            weights = np.ones(idx.size)
        centroid = (pts * weights[:, None]).sum(axis=0) / weights.sum()
    else:  # dense samples joined where no vertex did (a box between a coarse can's rims)
        centroid = region_pts.mean(axis=0)
    region_normals = region_normals / np.maximum(np.linalg.norm(region_normals, axis=1, keepdims=True), 1e-12)
    samples_obj = normals_obj = None
    if T_world_obj is not None:
        T = np.asarray(T_world_obj, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise AffordanceError(f"T_world_obj must be a finite 4x4 matrix, got shape {T.shape}")
        R_obj_world = T[:3, :3].T
        samples_obj = (region_pts - T[:3, 3]) @ R_obj_world.T
        normals_obj = region_normals @ R_obj_world.T
    return AffordanceRegion(
        vertex_indices=idx,
        points_world=pts,
        centroid_world=centroid,
        vote_fraction=fraction[:n],
        seen_count=seen[:n],
        inside_count=inside[:n],
        views_used=tuple(v.camera.name for v in boxed),
        boxes_px=tuple(boxes_px),
        tau=float(tau),
        min_views=need,
        visibility=tuple(methods),
        sampling=sampling,
        samples_world=region_pts,
        sample_normals_world=region_normals,
        samples_obj=samples_obj,
        sample_normals_obj=normals_obj,
        sample_faces=region_faces,
    )


# --------------------------------------------------------------------------- private helpers
def _scene_mesh(object_mesh_world: trimesh.Trimesh, occluders: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    meshes = [object_mesh_world] + [m for m in occluders if len(m.faces)]
    scene = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False) for m in meshes])
    return scene


def _vertex_area_weights(mesh: trimesh.Trimesh) -> np.ndarray:
    faces = np.asarray(mesh.faces)
    weights = np.zeros(len(mesh.vertices))
    if faces.size:
        area = np.asarray(mesh.area_faces) / 3.0
        for k in range(3):
            np.add.at(weights, faces[:, k], area)
    return weights


def _empty_region_error(views, boxed, seen, inside, fraction, per_view_seen, tau, min_views) -> EmptyAffordanceRegionError:
    counts = ", ".join(f"'{name}': {s} seen, {i} in box" for name, s, i in per_view_seen)
    if not boxed:
        names = ", ".join(f"'{v.camera.name}'" for v in views) or "none"
        return EmptyAffordanceRegionError(
            f"affordance region is empty: no view gave a box (views: {names})", reason="no_boxes"
        )
    if not np.any(seen > 0):
        return EmptyAffordanceRegionError(
            f"affordance region is empty: no boxed view sees the object ({counts})", reason="not_visible"
        )
    if not np.any(inside > 0):
        return EmptyAffordanceRegionError(
            f"affordance region is empty: no visible vertex of the object lies in any box ({counts})",
            reason="boxes_miss_object",
        )
    eligible = seen >= min_views
    best = float(np.nanmax(np.where(eligible, fraction, np.nan))) if np.any(eligible) else float("nan")
    return EmptyAffordanceRegionError(
        f"affordance region is empty: the boxes disagree, no vertex is in the box of at least "
        f"{tau:.2f} of the views that see it (best {best:.2f}, min_views {min_views}; {counts})",
        reason="boxes_disagree",
    )
