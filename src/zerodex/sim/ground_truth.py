"""Ground truth of a simulated scene, for `sim/` and `bench/` only: object poses, part centres and
meshes in the world frame, per-view visible fractions of every part, and the success checks.

Success: `evaluate_success(spec, world, history)` judges every condition of a scenario, the
state conditions on the world as it is and the history conditions (a wok toss: the food left the
wok and came back) on a `PoseHistory` of true object poses sampled during an execution;
`condition_summary` words a condition from the same fields, for `zerodex sim list`.

Visible fraction of a part in a view = (pixels where the segmentation render shows one of the
part's geoms) / (pixels the part would cover if nothing occluded it). The unoccluded area is
computed by projecting the part's convex pieces through the camera and filling the convex hull
of each piece's projected vertices (exact for convex pieces, which every object piece is), so
no extra render per part is needed. Self-occlusion by the object's other parts counts as
occlusion.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import cv2
import numpy as np
import trimesh

from zerodex.geometry.camera import Camera
from zerodex.geometry.se3 import transform_points
from zerodex.sim.errors import SimError
from zerodex.sim.scenarios.spec import Condition, ScenarioSpec
from zerodex.sim.world import World

#: Group name of objects a scenario adds as distractors.
DISTRACTOR_GROUP = "distractor"


@dataclass(frozen=True, eq=False)
class PoseHistory:
    """True object poses sampled during an execution (simulator truth: `bench/` and `sim/` only).

    t_s: (T,) float64 seconds, strictly increasing (T >= 1); T_world_obj: object name -> (T, 4, 4)
    float64 poses at those times. Arrays are copied and read-only.
    """

    t_s: np.ndarray
    T_world_obj: Mapping[str, np.ndarray]

    def __post_init__(self) -> None:
        t = np.array(self.t_s, dtype=np.float64).reshape(-1)
        if t.size == 0 or not np.all(np.isfinite(t)):
            raise SimError(f"PoseHistory: t_s must be 1 or more finite times, got {t.size} value(s)")
        if np.any(np.diff(t) <= 0.0):
            raise SimError("PoseHistory: t_s must be strictly increasing")
        t.setflags(write=False)
        poses = {}
        for name, T in self.T_world_obj.items():
            arr = np.array(T, dtype=np.float64)
            if arr.shape != (t.size, 4, 4) or not np.all(np.isfinite(arr)):
                raise SimError(f"PoseHistory: object '{name}': poses must be ({t.size}, 4, 4) finite, got {arr.shape}")
            arr.setflags(write=False)
            poses[str(name)] = arr
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "T_world_obj", MappingProxyType(poses))

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def objects(self) -> tuple[str, ...]:
        return tuple(self.T_world_obj)

    def poses(self, name: str) -> np.ndarray:
        """(T, 4, 4) poses of object `name`; SimError naming the recorded objects otherwise."""
        try:
            return self.T_world_obj[name]
        except KeyError:
            raise SimError(f"PoseHistory: no object '{name}' (recorded: {', '.join(self.T_world_obj) or 'none'})") from None

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> PoseHistory:
        """From `{"t_s": (T,), "objects": {name: (T, 4, 4)}}` (extra keys such as "rate_hz" are
        ignored): the form `SimEnv` reports as `report.sim_only["pose_history"]`."""
        try:
            return cls(doc["t_s"], doc["objects"])
        except (KeyError, TypeError) as exc:
            raise SimError(f"PoseHistory.from_dict: needs 't_s' and 'objects', got {sorted(doc) if isinstance(doc, Mapping) else type(doc).__name__}: {exc}") from None

    def save_npz(self, path: str | Path) -> Path:
        """Write `t_s` and one (T, 4, 4) array per object (key 'T_world_obj/<name>') atomically."""
        import io

        from zerodex.atomic import write_bytes_atomic

        buf = io.BytesIO()
        np.savez_compressed(buf, t_s=self.t_s, **{f"T_world_obj/{n}": T for n, T in self.T_world_obj.items()})
        return write_bytes_atomic(path, buf.getvalue())

    @classmethod
    def load_npz(cls, path: str | Path) -> PoseHistory:
        """Read a file written by `save_npz`; SimError for a missing or malformed file."""
        try:
            with np.load(Path(path)) as z:
                return cls(z["t_s"], {k.partition("/")[2]: z[k] for k in z.files if k.startswith("T_world_obj/")})
        except (OSError, KeyError, ValueError) as exc:
            raise SimError(f"{path}: not a pose history: {exc}") from None


@dataclass(eq=False)
class PoseRecorder:
    """Collects a `PoseHistory` from a world: call `sample(t_s)` after each control step.

    names: the objects to record (default: every library object of the world).
    """

    world: World
    names: tuple[str, ...] | None = None
    _t: list[float] = field(default_factory=list, repr=False)
    _T: dict[str, list[np.ndarray]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.names = tuple(self.names) if self.names is not None else tuple(self.world.objects)
        self._T = {n: [] for n in self.names}

    def sample(self, t_s: float) -> None:
        """Record every object's current pose (the world's `data` after a step) at time `t_s`."""
        for n in self.names:
            self._T[n].append(self.world.T_world_obj(n))
        self._t.append(float(t_s))

    def history(self) -> PoseHistory:
        return PoseHistory(np.array(self._t), {n: np.array(v) for n, v in self._T.items()})


@dataclass(frozen=True, eq=False)
class ObjectTruth:
    """One object's ground truth. T_world_obj 4x4; part_centers_world: part -> (3,) metres;
    center_world: (3,) centre of its bounding box; group: its scenario entry name or 'distractor'."""

    name: str
    category: str
    group: str
    T_world_obj: np.ndarray
    part_names: tuple[str, ...]
    part_centers_world: dict[str, np.ndarray]
    center_world: np.ndarray
    fixed: bool
    model: Any  # the library's ObjectModel (object-frame meshes, regions)

    def mesh_world(self) -> trimesh.Trimesh:
        """The object's triangle mesh in the world frame (face_attributes['part_index'] kept)."""
        mesh = self.model.mesh_obj()
        mesh.apply_transform(self.T_world_obj)
        return mesh

    def part_mesh_world(self, part: str) -> trimesh.Trimesh:
        mesh = self.model.part_mesh_obj(part)
        mesh.apply_transform(self.T_world_obj)
        return mesh


@dataclass(frozen=True, eq=False)
class ViewTruth:
    """Segmentation truth of one camera.

    labels_map: (H, W) int32 index into `GroundTruth.labels` ((object, primary part); 0 background).
    visible_fraction / visible_px / unoccluded_px: keyed by (object, part) for every part of
    every library object; fraction is 0 when the part is out of view (unoccluded_px = 0).
    """

    camera: str
    labels_map: np.ndarray
    visible_fraction: dict[tuple[str, str], float]
    visible_px: dict[tuple[str, str], int]
    unoccluded_px: dict[tuple[str, str], int]


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """Everything known about a simulated scene at one instant."""

    scenario: str
    seed: int
    instruction: str
    objects: dict[str, ObjectTruth]
    roles: dict[str, tuple[str, ...]]
    targets_world: dict[str, np.ndarray]
    labels: tuple[tuple[str, str], ...]
    views: dict[str, ViewTruth]

    def object_of_label(self, label: int) -> tuple[str, str]:
        """(object, part) of a segmentation label id."""
        return self.labels[int(label)]

    def to_dict(self) -> dict[str, Any]:
        """A JSON document of the ground truth (scene.json), without meshes and segmentation maps."""
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "instruction": self.instruction,
            "roles": {k: list(v) for k, v in self.roles.items()},
            "targets_world": {k: _r(v) for k, v in self.targets_world.items()},
            "objects": {
                name: {
                    "category": o.category,
                    "group": o.group,
                    "fixed": o.fixed,
                    "T_world_obj": [_r(row) for row in o.T_world_obj],
                    "center_world": _r(o.center_world),
                    "part_centers_world": {p: _r(c) for p, c in o.part_centers_world.items()},
                }
                for name, o in self.objects.items()
            },
            "labels": [list(lbl) for lbl in self.labels],
            "visible_fraction": {
                cam: {f"{o}/{p}": round(float(f), 4) for (o, p), f in v.visible_fraction.items()}
                for cam, v in self.views.items()
            },
        }


def object_truths(world: World, groups: dict[str, str]) -> dict[str, ObjectTruth]:
    """Current ground truth of every library object of `world`; `groups` maps name -> entry group."""
    out = {}
    for name, obj in world.objects.items():
        T = world.T_world_obj(name)
        centers = {p: transform_points(T, obj.part_center_obj(p)) for p in obj.part_names}
        bounds = obj.bounds_obj()
        out[name] = ObjectTruth(
            name=name,
            category=obj.category,
            group=groups.get(name, name),
            T_world_obj=T,
            part_names=tuple(obj.part_names),
            part_centers_world=centers,
            center_world=transform_points(T, bounds.mean(axis=0)),
            fixed=_is_fixed(world, name),
            model=obj,
        )
    return out


def view_truth(world: World, camera: Camera, geom_ids: np.ndarray) -> ViewTruth:
    """Segmentation labels and every part's visible fraction in one rendered view.

    geom_ids: (H, W) int32 geom id per pixel (-1 background) from `Renderer.render(segmentation=True)`
    at `camera`'s size and pose.
    """
    if geom_ids.shape != (camera.height, camera.width):
        raise SimError(
            f"camera '{camera.name}': segmentation is {geom_ids.shape[1]}x{geom_ids.shape[0]}, "
            f"camera is {camera.width}x{camera.height}"
        )
    lut = np.concatenate([[0], world.geom_label]).astype(np.int32)
    labels_map = lut[geom_ids + 1]
    fractions: dict[tuple[str, str], float] = {}
    visible: dict[tuple[str, str], int] = {}
    unoccluded: dict[tuple[str, str], int] = {}
    for name, obj in world.objects.items():
        T = world.T_world_obj(name)
        piece_masks = [_piece_silhouette(camera, T, piece) for piece in obj.pieces]
        for part in obj.part_names:
            idx = obj.piece_indices(part)
            sil = np.zeros((camera.height, camera.width), dtype=bool)
            for i in idx:
                if piece_masks[i] is not None:
                    sil |= piece_masks[i]
            seen = np.isin(geom_ids, world.part_geom_ids(name, part))
            n_sil = int(sil.sum())
            n_vis = int((seen & sil).sum())
            visible[(name, part)] = int(seen.sum())
            unoccluded[(name, part)] = n_sil
            fractions[(name, part)] = 0.0 if n_sil == 0 else min(1.0, n_vis / n_sil)
    return ViewTruth(camera.name, labels_map, fractions, visible, unoccluded)


def evaluate_success(
    scenario_spec: ScenarioSpec,
    world: World,
    history: PoseHistory | Mapping[str, Any] | None = None,
    instances: dict[str, list[str]] | None = None,
) -> dict[str, Any]:
    """Judge every success condition of `scenario_spec`; the scenario succeeds when all hold.

    State conditions read `world` as it is (call it at the end of an execution); history
    conditions read `history` (None: they are not met, with the reason; a mapping is read with
    `PoseHistory.from_dict`, the form of `report.sim_only["pose_history"]`). An object the
    history lacks (a non-free one) is read from the world. instances: entry (group) name -> its
    object names (default: read from the world's object names, as the scene names them).
    Returns {"success": bool, "conditions": [one dict per condition, in the spec's order, with
    "kind", "summary" (`condition_summary`), "description", "satisfied", "value" (the measured
    quantity: fraction, tilt, depth) and "need" (its threshold), plus the kind's details]}.
    """
    world.forward()
    if history is not None and not isinstance(history, PoseHistory):
        history = PoseHistory.from_dict(history)
    if instances is None:
        instances = instances_of(scenario_spec, world)
    results = [_evaluate_condition(world, cond, instances, history) for cond in scenario_spec.success]
    return {
        "success": bool(all(r["satisfied"] for r in results)),
        "conditions": results,
    }


def evaluate_conditions(
    world: World, spec: ScenarioSpec, instances: dict[str, list[str]], pose_history: PoseHistory | Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """`evaluate_success(spec, world, pose_history, instances)` in the argument order of the first scenes."""
    return evaluate_success(spec, world, pose_history, instances)


def condition_summary(cond: Condition) -> str:
    """One line saying what `cond` checks, from the fields `evaluate_success` reads."""
    objs = ", ".join(cond.objects)
    where = f"{cond.region_of}'s {cond.part} region" if cond.region_of else ""
    centre = "centre" if cond.point_part is None else f"{cond.point_part} centre"
    if cond.kind == "in_region":
        return f"every {objs} has its {centre} in {where}"
    if cond.kind == "fraction_in_region":
        return f"at least {cond.fraction:.0%} of {objs} have their {centre}s in {where}"
    if cond.kind == "pouring":
        return (
            f"{objs} tilted >= {cond.min_tilt_deg:g} deg with its {cond.tip_part} over {where} "
            f"(up to {cond.max_height_above_m * 100:g} cm above it)"
        )
    if cond.kind == "moved_down":
        return f"{objs} at least {cond.min_depth_m * 100:g} cm lower than at the start"
    share = "every one" if cond.fraction >= 1.0 else f"at least {cond.fraction:.0%}"
    return (
        f"{share} of {objs} lay in {where}, rose >= {cond.min_rise_m * 100:g} cm above its top for "
        f">= {cond.min_away_s:g} s and lies in it at the end (pose history)"
    )


def instances_of(spec: ScenarioSpec, world: World) -> dict[str, list[str]]:
    """Entry (group) name -> the world's object names it produced ('<name>' for a single instance,
    '<name>_<i>' for counted ones, in index order), and the distractors."""
    out: dict[str, list[str]] = {}
    for entry in spec.objects:
        if entry.count == 1:
            out[entry.name] = [entry.name] if entry.name in world.objects else []
        else:
            out[entry.name] = _indexed(entry.name, world.objects)
    out[DISTRACTOR_GROUP] = _indexed(DISTRACTOR_GROUP, world.objects)
    return out


def expand_names(names: list[str], instances: dict[str, list[str]]) -> list[str]:
    """Group names -> their instances; instance names pass through."""
    out: list[str] = []
    for n in names:
        out.extend(instances.get(n, [n]))
    return out


def region_contains(world: World, container: str, part: str, points_world: np.ndarray) -> np.ndarray:
    """(N,) bool: which (N, 3) world points lie in the `part` region of object `container`."""
    obj = world.objects[container]
    region = obj.region(part)
    T = world.T_world_obj(container)
    pts_obj = (np.atleast_2d(points_world) - T[:3, 3]) @ T[:3, :3]
    return region.contains_obj(pts_obj)


def object_center_world(world: World, name: str, part: str | None = None) -> np.ndarray:
    """(3,) world centre of an object's bounding box, or of its `part` (`part_center_obj`) when
    given: what region checks test."""
    obj = world.objects[name]
    centre_obj = obj.bounds_obj().mean(axis=0) if part is None else obj.part_center_obj(part)
    return transform_points(world.T_world_obj(name), centre_obj)


# ---------------------------------------------------------------------------- private
def _evaluate_condition(
    world: World, cond: Condition, instances: dict[str, list[str]], history: PoseHistory | None
) -> dict[str, Any]:
    names = expand_names(cond.objects, instances)
    container = None
    if cond.region_of:
        (container,) = expand_names([cond.region_of], instances)
    out: dict[str, Any] = {
        "kind": cond.kind,
        "summary": condition_summary(cond),
        "description": cond.description,
        "objects": names,
        "region_of": container,
    }
    if cond.kind in ("in_region", "fraction_in_region"):
        centres = np.array([object_center_world(world, n, cond.point_part) for n in names]).reshape(-1, 3)
        inside = region_contains(world, container, cond.part, centres) if len(names) else np.zeros(0, bool)
        frac = float(inside.mean()) if len(names) else 0.0
        need = 1.0 if cond.kind == "in_region" else cond.fraction
        out.update(inside={n: bool(b) for n, b in zip(names, inside)}, fraction=frac, value=frac, need=need,
                   satisfied=bool(len(names) > 0 and frac >= need - 1e-9))
        return out
    if cond.kind == "moved_down":
        depths = {}
        for n in names:
            z0 = history.poses(n)[0, 2, 3] if history is not None and n in history.T_world_obj else _placed_z(world, n)
            depths[n] = float(z0 - world.T_world_obj(n)[2, 3])
        worst = min(depths.values()) if depths else 0.0
        out.update(depth_m=depths, value=worst, need=cond.min_depth_m,
                   satisfied=bool(depths and worst >= cond.min_depth_m - 1e-9))
        return out
    if cond.kind == "left_and_returned":
        return _left_and_returned(world, cond, names, container, history, out)
    # pouring
    (pourer,) = names[:1]
    T = world.T_world_obj(pourer)
    tilt_deg = float(np.degrees(np.arccos(np.clip(T[2, 2], -1.0, 1.0))))
    tip_world = transform_points(T, world.objects[pourer].part_center_obj(cond.tip_part))
    region = world.objects[container].region(cond.part)
    Tc = world.T_world_obj(container)
    tip_c = (tip_world - Tc[:3, 3]) @ Tc[:3, :3]
    lo, hi = np.asarray(region.box_min_obj), np.asarray(region.box_max_obj)
    over = bool(np.all(tip_c[:2] >= lo[:2]) and np.all(tip_c[:2] <= hi[:2]))
    height = float(tip_c[2] - hi[2])
    above = bool(lo[2] <= tip_c[2] <= hi[2] + cond.max_height_above_m)
    out.update(
        tilt_deg=tilt_deg,
        tip_over_region=over,
        tip_height_above_region_m=height,
        value=tilt_deg,
        need=cond.min_tilt_deg,
        satisfied=bool(tilt_deg >= cond.min_tilt_deg and over and above),
    )
    return out


def _left_and_returned(
    world: World, cond: Condition, names: list[str], container: str, history: PoseHistory | None, out: dict[str, Any]
) -> dict[str, Any]:
    out.update(need=cond.fraction)
    if history is None:
        out.update(value=None, satisfied=False, reason="needs a pose history of the execution (none given)")
        return out
    region = world.objects[container].region(cond.part)
    rim_z = float(region.box_max_obj[2])
    if container in history.T_world_obj:
        T_c = history.poses(container)  # (T, 4, 4)
    else:  # a fixed container is not recorded: it stayed where it is
        T_c = np.repeat(world.T_world_obj(container)[None], len(history), axis=0)
    t = history.t_s
    per: dict[str, dict[str, Any]] = {}
    for n in names:
        c_obj = world.objects[n].bounds_obj().mean(axis=0)
        T_o = history.poses(n)
        p_world = T_o[:, :3, :3] @ c_obj + T_o[:, :3, 3]  # (T, 3) centre in the world
        p_c = np.einsum("tji,tj->ti", T_c[:, :3, :3], p_world - T_c[:, :3, 3])  # in the container's frame
        rise = p_c[:, 2] - rim_z
        away_s = _longest_run_s(t, rise >= cond.min_rise_m)
        left = bool(np.any(rise >= cond.min_rise_m) and away_s >= cond.min_away_s - 1e-9)
        inside = region.contains_obj(p_c[[0, -1]])
        started, back = bool(inside[0]), bool(inside[1])  # food dropped in from above was never in it
        per[n] = {"max_rise_m": float(rise.max()), "away_s": away_s, "started_in": started, "left": left,
                  "back": back, "left_and_returned": started and left and back}
    frac = float(np.mean([v["left_and_returned"] for v in per.values()])) if per else 0.0
    out.update(per_object=per, fraction=frac, value=frac, satisfied=bool(per and frac >= cond.fraction - 1e-9))
    return out


def _longest_run_s(t_s: np.ndarray, mask: np.ndarray) -> float:
    """Longest time span (last minus first sample) of consecutive True samples; 0 for none or one."""
    best, start = 0.0, None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if start is not None and (not m or i == len(mask) - 1):
            end = i if m else i - 1
            best = max(best, float(t_s[end] - t_s[start]))
            start = None
    return best


def _placed_z(world: World, name: str) -> float:
    """World z of an object's origin where the scene placed it (the model's reference pose: its
    joint at zero; a child of the world body)."""
    bid = world.object_body_ids[name]
    return float(world.model.body_pos[bid][2])


def _indexed(group: str, names) -> list[str]:
    pat = re.compile(re.escape(group) + r"_(\d+)$")
    found = [(int(m.group(1)), n) for n in names if (m := pat.match(n))]
    return [n for _, n in sorted(found)]


def _piece_silhouette(camera: Camera, T_world_obj: np.ndarray, piece) -> np.ndarray | None:
    """(H, W) bool: pixels whose centre lies inside the convex hull of a convex piece's projection
    (OpenGL's coverage rule, so it matches the render's pixels); None if out of view or behind."""
    verts_world = transform_points(T_world_obj, np.asarray(piece.mesh_obj().vertices))
    proj = camera.project(verts_world)
    if not np.all(proj.in_front):
        return None  # a piece straddling the camera plane: not a case of this tabletop
    uv = proj.uv_px
    u0, v0 = int(np.floor(uv[:, 0].min())), int(np.floor(uv[:, 1].min()))
    u1, v1 = int(np.ceil(uv[:, 0].max())), int(np.ceil(uv[:, 1].max()))
    u0, v0 = max(u0, 0), max(v0, 0)
    u1, v1 = min(u1, camera.width - 1), min(v1, camera.height - 1)
    if u1 < u0 or v1 < v0:
        return None
    hull = cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2).astype(np.float64)
    if len(hull) < 3:
        return None
    uu, vv = np.meshgrid(np.arange(u0, u1 + 1, dtype=np.float64), np.arange(v0, v1 + 1, dtype=np.float64))
    inside = np.ones(uu.shape, dtype=bool)
    area2 = float(np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1]))
    sign = 1.0 if area2 > 0 else -1.0
    for (a_u, a_v), (b_u, b_v) in zip(hull, np.roll(hull, -1, axis=0)):
        inside &= sign * ((b_u - a_u) * (vv - a_v) - (b_v - a_v) * (uu - a_u)) >= 0.0
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    mask[v0 : v1 + 1, u0 : u1 + 1] = inside
    return mask


def _is_fixed(world: World, name: str) -> bool:
    import mujoco

    bid = world.object_body_ids[name]
    jnt = world.model.body_jntadr[bid]
    return bool(jnt < 0 or world.model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE)


def _r(v: np.ndarray) -> list[float]:
    return [round(float(x), 6) for x in np.asarray(v).reshape(-1)]
