"""The ground truth the simulated VLM answers from: views with label maps, objects, parts, the task.

It is the simulated VLM's own narrow view of a scene, built from the simulator's ground truth by
`from_world`, or by hand in tests. Label maps hold one integer per pixel naming the surface seen
there (a part of an object, or 0 for anything unlabelled: table, robot, background).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.sim.sim_vlm.errors import SimVLMError
from zerodex.sim.sim_vlm.seed_key import SeedKey

#: Label of pixels that show no object part.
UNLABELLED = 0

Mode = Literal["pick", "tool"]
Aim = Literal["visible_centre", "region", "centroid"]


@dataclass(frozen=True, eq=False)
class LabelledView:
    """One camera's rendered view as the simulated VLM sees it: the camera and an (H, W) int32 map
    of surface labels (not `zerodex.sim.ground_truth.ViewTruth`, the simulator's fuller record)."""

    camera: Camera
    labels: np.ndarray

    def __post_init__(self) -> None:
        labels = np.asarray(self.labels)
        if labels.shape != (self.camera.height, self.camera.width):
            raise SimVLMError(
                f"view '{self.camera.name}': label map has shape {labels.shape}, camera is "
                f"{self.camera.width}x{self.camera.height} (expected ({self.camera.height}, {self.camera.width}))"
            )
        if not np.issubdtype(labels.dtype, np.integer):
            raise SimVLMError(f"view '{self.camera.name}': label map must be integer, got dtype {labels.dtype}")
        labels = labels.astype(np.int32, copy=True)
        labels.setflags(write=False)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "_mask_cache", {})
        object.__setattr__(self, "_centre_cache", {})

    @property
    def name(self) -> str:
        return self.camera.name

    def mask(self, labels: tuple[int, ...]) -> np.ndarray:
        """(H, W) bool, read-only: pixels showing any of the given labels (cached per label set)."""
        key = tuple(sorted(int(v) for v in labels))
        cache: dict[tuple[int, ...], np.ndarray] = self._mask_cache  # type: ignore[attr-defined]
        mask = cache.get(key)
        if mask is None:
            mask = self.labels == key[0] if len(key) == 1 else np.isin(self.labels, np.asarray(key, dtype=np.int32))
            mask.setflags(write=False)
            cache[key] = mask
        return mask

    def visible_centre(self, labels: tuple[int, ...]) -> np.ndarray | None:
        """(2,) pixel (u, v) at the centre of the labels' visible portion (see `visible_centre_px`), cached."""
        from zerodex.sim.sim_vlm.pointing import visible_centre_px

        key = tuple(sorted(int(v) for v in labels))
        cache: dict[tuple[int, ...], np.ndarray | None] = self._centre_cache  # type: ignore[attr-defined]
        if key not in cache:
            centre = visible_centre_px(self.mask(key))
            if centre is not None:
                centre.setflags(write=False)
            cache[key] = centre
        return cache[key]

    def visible_centroid(self, labels: tuple[int, ...]) -> np.ndarray | None:
        """(2,) pixel (u, v) centroid of the labels' visible pixels (not snapped onto them), or None."""
        centre = self.visible_centre(labels)  # fills the mask cache; None when nothing is visible
        if centre is None:
            return None
        vs, us = np.nonzero(self.mask(labels))
        return np.array([us.mean(), vs.mean()])

    def members_centroid(self, members: tuple[tuple[int, ...], ...]) -> np.ndarray | None:
        """(2,) mean of the visible centroids of several label sets (instances), each counted once;
        instances with no visible pixel are left out; None when none is visible."""
        centres = [c for c in (self.visible_centroid(m) for m in members) if c is not None]
        return np.mean(centres, axis=0) if centres else None

    def label_at(self, uv_px: np.ndarray) -> int:
        """Label of the pixel containing (u, v); the point must lie in the image."""
        u = int(np.clip(np.rint(uv_px[0]), 0, self.camera.width - 1))
        v = int(np.clip(np.rint(uv_px[1]), 0, self.camera.height - 1))
        return int(self.labels[v, u])


@dataclass(frozen=True, eq=False)
class SurfaceTruth:
    """Something a query can point at: an object part, or a whole object.

    labels: segmentation labels that show it; centre_world: (3,) its centre (metres, world frame);
    visible_fraction: per view name, the fraction of it that is visible there (0 when out of frame).
    aim: how a point at it is aimed (see `pointing.point_in_view`): "visible_centre" for surfaces;
    "region" for places ('opening', 'support': the centre of a cavity or a top, seen through the
    object's own surfaces, whose labels are `owner_labels`); "centroid" for a group of instances
    (the centroid of their visible pixels, which may fall between them).
    members: for a group, each instance's labels; then the group is aimed at the mean of the
    visible instances' centroids, each instance counted once as in the group's centre (the mean
    of the instances' centres), not weighted by how many pixels it covers.
    """

    object_name: str
    part_name: str | None
    labels: tuple[int, ...]
    centre_world: np.ndarray
    visible_fraction: Mapping[str, float]
    aim: Aim = "visible_centre"
    owner_labels: tuple[int, ...] = ()
    members: tuple[tuple[int, ...], ...] = ()

    def __post_init__(self) -> None:
        centre = np.asarray(self.centre_world, dtype=np.float64).reshape(-1)
        if centre.shape != (3,) or not np.all(np.isfinite(centre)):
            raise SimVLMError(f"{self.key}: centre_world must be 3 finite numbers, got {centre.tolist()}")
        if not self.labels or any(int(v) == UNLABELLED for v in self.labels):
            raise SimVLMError(f"{self.key}: labels must be non-empty and exclude {UNLABELLED}, got {self.labels}")
        for view, frac in self.visible_fraction.items():
            if not 0.0 <= float(frac) <= 1.0:
                raise SimVLMError(f"{self.key}: visible fraction in view '{view}' must be in 0..1, got {frac}")
        centre.setflags(write=False)
        object.__setattr__(self, "centre_world", centre)
        if self.aim not in ("visible_centre", "region", "centroid"):
            raise SimVLMError(f"{self.key}: aim must be visible_centre, region or centroid, got {self.aim!r}")
        object.__setattr__(self, "labels", tuple(int(v) for v in self.labels))
        object.__setattr__(self, "owner_labels", tuple(int(v) for v in (self.owner_labels or self.labels)))
        object.__setattr__(self, "members", tuple(tuple(int(v) for v in m) for m in self.members))
        object.__setattr__(self, "visible_fraction", MappingProxyType({k: float(v) for k, v in self.visible_fraction.items()}))

    @property
    def key(self) -> str:
        return self.object_name if self.part_name is None else f"{self.object_name}/{self.part_name}"

    def fraction_in(self, view: str) -> float:
        return self.visible_fraction.get(view, 0.0)


@dataclass(frozen=True, eq=False)
class ObjectSurfaces:
    """An object as the surfaces a query can point at: unique name, category, its parts by part name,
    and the object as a whole (not `zerodex.sim.ground_truth.ObjectTruth`, which holds pose and meshes)."""

    name: str
    category: str
    whole: SurfaceTruth
    parts: Mapping[str, SurfaceTruth] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parts", MappingProxyType(dict(self.parts)))

    def surface(self, part_name: str | None) -> SurfaceTruth:
        """The named part, or the whole object for None; unknown part names raise."""
        if part_name is None:
            return self.whole
        try:
            return self.parts[part_name]
        except KeyError:
            raise SimVLMError(
                f"object '{self.name}' ({self.category}) has no part '{part_name}'; parts: {', '.join(self.parts) or 'none'}"
            ) from None


@dataclass(frozen=True)
class TaskTruth:
    """What the scenario asks and its true answer: roles, mode, the parts each step refers to.

    Tool mode: the hand grasps `tool` at `grasp_part` and brings its `tip_part` to `target` (at
    `apply_part`, None for the object as a whole). Pick mode: the hand grasps `target` at
    `grasp_part` and brings it to `destination` (at `place_part`). `ends_at_destination` (tool
    mode): the skill carries the target into `destination` (a sweep into a dustpan), so the
    tool's working end finishes there. `final_step` ends the plan (RELEASE or HOLD). `success` says whether the scenario's success check holds now (None when
    unknown) and `holding` what the hand holds, both for long-horizon verification.
    """

    instruction: str
    mode: Mode
    target: str
    tool: str | None = None
    destination: str | None = None
    grasp_part: str | None = "grasp"
    tip_part: str | None = "functional_tip"
    apply_part: str | None = None
    place_part: str | None = None
    final_step: Literal["RELEASE", "HOLD"] = "RELEASE"
    ends_at_destination: bool = False
    recipe: str | None = None
    subtasks: tuple[str, ...] = ()
    success: bool | None = None
    holding: str | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("pick", "tool"):
            raise SimVLMError(f"task mode must be 'pick' or 'tool', got {self.mode!r}")
        if self.mode == "tool" and self.tool is None:
            raise SimVLMError(f"task {self.instruction!r}: tool mode needs a tool object")
        if self.final_step not in ("RELEASE", "HOLD"):
            raise SimVLMError(f"task {self.instruction!r}: final_step must be RELEASE or HOLD, got {self.final_step!r}")

    @property
    def manipulated(self) -> str:
        """The object the hand grasps: the tool in tool mode, the target in pick mode."""
        return self.tool if self.mode == "tool" and self.tool is not None else self.target


@dataclass(frozen=True, eq=False)
class SimTruth:
    """Everything the simulated VLM knows about one scene state.

    seed_key: scenario, episode seed and object poses, the scene half of every random stream's
    identity (see `seed_key`); hand-built truths without one share the empty key.
    """

    views: tuple[LabelledView, ...]
    objects: Mapping[str, ObjectSurfaces]
    task: TaskTruth | None = None
    source: str = "<memory>"
    seed_key: SeedKey = field(default_factory=SeedKey)

    def __post_init__(self) -> None:
        names = [v.name for v in self.views]
        if not names:
            raise SimVLMError(f"{self.source}: ground truth has no views")
        if len(set(names)) != len(names):
            raise SimVLMError(f"{self.source}: duplicate view names in {names}")
        object.__setattr__(self, "views", tuple(self.views))
        object.__setattr__(self, "objects", MappingProxyType(dict(self.objects)))
        if self.task is not None:
            for role in ("tool", "target", "destination"):
                name = getattr(self.task, role)
                if name is not None and name not in self.objects:
                    raise SimVLMError(f"{self.source}: task role '{role}' names unknown object '{name}'")

    @property
    def view_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.views)

    def view(self, name: str) -> LabelledView:
        for v in self.views:
            if v.name == name:
                return v
        raise SimVLMError(f"{self.source}: no view named '{name}' (views: {', '.join(self.view_names)})")

    def object(self, name: str) -> ObjectSurfaces:
        try:
            return self.objects[name]
        except KeyError:
            raise SimVLMError(f"{self.source}: no object named '{name}' (objects: {', '.join(self.objects)})") from None

    def distractors(self, name: str) -> tuple[str, ...]:
        """Other objects of the same category as `name`, sorted by name."""
        category = self.object(name).category
        return tuple(sorted(o.name for o in self.objects.values() if o.category == category and o.name != name))

    @property
    def label_groups(self) -> Mapping[int, tuple[int, ...]]:
        """Each segmentation label -> all labels of the surface (part, or partless object) it shows."""
        groups = self.__dict__.get("_label_groups")
        if groups is None:
            built: dict[int, tuple[int, ...]] = {}
            for obj in self.objects.values():
                for surface in (obj.whole, *obj.parts.values()):
                    if surface is obj.whole and obj.parts:
                        continue
                    for label in surface.labels:
                        built.setdefault(label, surface.labels)
            groups = MappingProxyType(built)
            object.__setattr__(self, "_label_groups", groups)
        return groups

    def surface_by_label(self, label: int) -> SurfaceTruth | None:
        """The part (or partless object) a segmentation label belongs to; None for unlabelled pixels."""
        if label == UNLABELLED:
            return None
        for obj in self.objects.values():
            for part in obj.parts.values():
                if label in part.labels:
                    return part
            if label in obj.whole.labels:
                return obj.whole
        return None
