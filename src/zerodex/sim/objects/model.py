"""An object instance: its convex pieces, physical properties and semantic parts.

`ObjectModel` is what the library builds and what scenes, rendering and ground truth consume:
pieces for MuJoCo, a triangle mesh with per-face part labels for the pipeline, part centres
and the regions (inside of a container, top of a support) that success checks use.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import trimesh

from zerodex.sim.objects.errors import ObjectLibraryError
from zerodex.sim.objects.pieces import GeomPiece

REGION_PARTS = ("opening", "support")


@dataclass(frozen=True)
class SlideHold:
    """A joint that holds an object in its place by dry friction: a peg standing in a board.

    The object's body gets a slide joint along its own z axis (instead of a free joint) whose
    Coulomb friction `frictionloss_n` (newtons) it must overcome to move, within
    [-travel_down_m, travel_up_m] of where it was placed. A load under the friction moves it only
    by the solver's creep (see `SLIDE_SOLIMP_FRICTION`); a hammer strike, whose contact force
    peaks far above it for a few milliseconds, drives it. The joint is attached to the world, so
    the object holding it (the board) must be fixed to the table too. armature_kg: inertia added
    to the joint (the board material a driven peg drags along); it divides the solver's creep
    under a steady load by (mass + armature) / mass and barely changes a strike.
    """

    frictionloss_n: float
    travel_down_m: float
    travel_up_m: float = 0.0
    armature_kg: float = 0.05

    def __post_init__(self) -> None:
        if not self.frictionloss_n > 0.0:
            raise ObjectLibraryError(f"SlideHold: frictionloss_n must be > 0, got {self.frictionloss_n}")
        if self.armature_kg < 0.0:
            raise ObjectLibraryError(f"SlideHold: armature_kg must be >= 0, got {self.armature_kg}")
        if not self.travel_down_m > 0.0 or self.travel_up_m < 0.0:
            raise ObjectLibraryError(
                f"SlideHold: travel_down_m must be > 0 and travel_up_m >= 0, got {self.travel_down_m}, {self.travel_up_m}"
            )


@dataclass(frozen=True)
class PartRegion:
    """The region an item goes into ('opening') or onto ('support'), in the object frame.

    center_obj: the target point (centre of the cavity for an opening, centre of the top
    surface for a support), metres. box_min_obj / box_max_obj: an axis-aligned box in the
    object frame that an item's centre lies in when it is inside / on the region.
    """

    part: str
    center_obj: tuple[float, float, float]
    box_min_obj: tuple[float, float, float]
    box_max_obj: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.box_min_obj), np.asarray(self.box_max_obj)
        if np.any(hi <= lo):
            raise ObjectLibraryError(
                f"PartRegion {self.part!r}: box_max_obj {self.box_max_obj} must exceed box_min_obj {self.box_min_obj}"
            )

    def contains_obj(self, points_obj) -> np.ndarray:
        """(N,) bool: which of the (N, 3) object-frame points lie inside the region box."""
        p = np.atleast_2d(np.asarray(points_obj, dtype=float))
        return np.all((p >= np.asarray(self.box_min_obj)) & (p <= np.asarray(self.box_max_obj)), axis=1)


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """One object instance built by the library, everything in its object frame (metres, kg).

    The object frame has z up in the object's resting pose; `rest_height_m` is the height of
    its origin above a flat support it rests upright on. Piece i becomes the MuJoCo geom
    `<name>/<piece.part>/<i>`; `piece_indices(part)` lists the pieces of a part including those
    that carry it as an extra part (compact objects whose body is also their grasp area).
    `hold`: when set, a placed non-fixed object gets that friction-held slide joint instead of a
    free joint (`with_hold`); scenarios set it, categories do not.
    """

    name: str
    category: str
    pieces: tuple[GeomPiece, ...]
    mass_kg: float
    friction: tuple[float, float, float]
    rest_height_m: float
    part_names: tuple[str, ...]
    regions: tuple[PartRegion, ...] = ()
    condim: int = 4
    fixed_by_default: bool = False
    description: str = ""
    params: object = None
    hold: SlideHold | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.pieces:
            raise ObjectLibraryError(f"object {self.name!r}: no pieces")
        if self.mass_kg <= 0.0:
            raise ObjectLibraryError(f"object {self.name!r}: mass_kg must be > 0, got {self.mass_kg}")
        declared = set(self.part_names)
        used = {p for piece in self.pieces for p in piece.parts}
        if used != declared:
            raise ObjectLibraryError(
                f"object {self.name!r}: part_names {sorted(declared)} differ from the parts of its "
                f"pieces {sorted(used)}"
            )
        for required in ("grasp", "body"):
            if required not in declared:
                raise ObjectLibraryError(f"object {self.name!r}: has no {required!r} part")
        for region in self.regions:
            if region.part not in declared:
                raise ObjectLibraryError(
                    f"object {self.name!r}: region {region.part!r} names no part of {sorted(declared)}"
                )
        if self.condim not in (1, 3, 4, 6):
            raise ObjectLibraryError(f"object {self.name!r}: condim must be 1, 3, 4 or 6, got {self.condim}")

    def with_hold(self, hold: SlideHold | None) -> ObjectModel:
        """The same object held by `hold` (None: free again)."""
        return dataclasses.replace(self, hold=hold, _cache={})

    # ------------------------------------------------------------------ parts
    def piece_indices(self, part: str) -> tuple[int, ...]:
        """Indices into `pieces` (and geom suffixes) of the pieces that make up `part`."""
        self._check_part(part)
        return tuple(i for i, p in enumerate(self.pieces) if part in p.parts)

    def region(self, part: str) -> PartRegion:
        """The 'opening' or 'support' region of this object; ObjectLibraryError if it has none."""
        for r in self.regions:
            if r.part == part:
                return r
        raise ObjectLibraryError(
            f"object {self.name!r} ({self.category}): no region for part {part!r}; "
            f"regions: {[r.part for r in self.regions]}"
        )

    def mesh_obj(self) -> trimesh.Trimesh:
        """All pieces' watertight meshes concatenated, object frame.

        face_attributes["part_index"] (F,) int indexes `part_names` (the primary part of the face's
        piece); face_attributes["piece_index"] (F,) int indexes `pieces`; metadata["part_names"].
        """
        return self._full_mesh().copy()

    def face_part_labels(self) -> np.ndarray:
        """(F,) str: primary part name of each face of `mesh_obj()`."""
        mesh = self._full_mesh()
        return np.asarray(self.part_names, dtype=object)[mesh.face_attributes["part_index"]]

    def part_mesh_obj(self, part: str) -> trimesh.Trimesh:
        """Meshes of the pieces of `part` concatenated, object frame."""
        key = ("part_mesh", part)
        if key not in self._cache:
            self._cache[key] = _concatenate(self, self.piece_indices(part))
        return self._cache[key].copy()

    def part_center_obj(self, part: str) -> np.ndarray:
        """(3,) centre of a part in the object frame, metres.

        For 'opening' and 'support' (when the object declares that region): the centre of the
        region the item goes into / onto. Otherwise: the area-weighted centroid of the part's
        surface.
        """
        self._check_part(part)
        for r in self.regions:
            if r.part == part:
                return np.asarray(r.center_obj, dtype=float)
        key = ("part_center", part)
        if key not in self._cache:
            mesh = self.part_mesh_obj(part)
            areas = mesh.area_faces
            self._cache[key] = (mesh.triangles_center * areas[:, None]).sum(axis=0) / areas.sum()
        return self._cache[key].copy()

    def bounds_obj(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds of the whole object in the object frame."""
        return self._full_mesh().bounds.copy()

    def _full_mesh(self) -> trimesh.Trimesh:
        if "mesh" not in self._cache:
            self._cache["mesh"] = _concatenate(self, range(len(self.pieces)))
        return self._cache["mesh"]

    def _check_part(self, part: str) -> None:
        if part not in self.part_names:
            raise ObjectLibraryError(
                f"object {self.name!r} ({self.category}): no part {part!r}; parts: {list(self.part_names)}"
            )


def _concatenate(obj: ObjectModel, indices) -> trimesh.Trimesh:
    verts, faces, part_idx, piece_idx = [], [], [], []
    offset = 0
    part_pos = {p: i for i, p in enumerate(obj.part_names)}
    for i in indices:
        m = obj.pieces[i].mesh_obj()
        verts.append(np.asarray(m.vertices))
        faces.append(np.asarray(m.faces) + offset)
        offset += len(m.vertices)
        part_idx.append(np.full(len(m.faces), part_pos[obj.pieces[i].part], dtype=np.int64))
        piece_idx.append(np.full(len(m.faces), i, dtype=np.int64))
    mesh = trimesh.Trimesh(
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces),
        process=False,
        face_attributes={"part_index": np.concatenate(part_idx), "piece_index": np.concatenate(piece_idx)},
    )
    mesh.metadata["part_names"] = tuple(obj.part_names)
    mesh.metadata["object_name"] = obj.name
    return mesh
