"""Known objects of a capture: meshes and world poses the pipeline may use (not ground truth).

On a real rig they come from scanning and pose estimation; in simulation from the scene's object
models at their poses. Stored in a capture directory as `objects/objects.json` and
`objects/<name>.ply` (docs/capture-format.md).
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from zerodex.atomic import write_bytes_atomic, write_json_atomic
from zerodex.errors import ZeroDexError
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import rigid_transform

OBJECTS_DIR = "objects"
OBJECTS_FILE = "objects.json"
OBJECTS_FORMAT = "zerodex-objects"


class KnownObjectsError(ZeroDexError):
    """The known-objects description of a capture is malformed."""


@dataclass(frozen=True, eq=False)
class KnownObject:
    """An object whose shape and pose are known: `mesh_obj` in its own frame, `T_world_obj` its pose.

    `fixed`: part of the static scene (table, stove, shelf) rather than something to manipulate.
    """

    name: str
    category: str
    mesh_obj: trimesh.Trimesh
    T_world_obj: np.ndarray
    fixed: bool = False

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise KnownObjectsError(f"object name must be non-empty and contain no '/', got {self.name!r}")
        try:
            T = rigid_transform(self.T_world_obj, f"object '{self.name}': T_world_obj")
        except GeometryError as exc:
            raise KnownObjectsError(str(exc)) from None
        if len(self.mesh_obj.faces) == 0:
            raise KnownObjectsError(f"object '{self.name}': mesh has no faces")
        object.__setattr__(self, "T_world_obj", T)

    def mesh_world(self) -> trimesh.Trimesh:
        """A copy of the mesh in the world frame."""
        mesh = self.mesh_obj.copy()
        mesh.apply_transform(self.T_world_obj)
        return mesh


def connected_pieces(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """The mesh's connected pieces with 4 vertices or more (what collides as one convex hull each),
    or the whole mesh when it has none."""
    pieces = [p for p in mesh.split(only_watertight=False) if len(p.vertices) >= 4]
    return pieces or [mesh]


def hull_halfspaces(mesh: trimesh.Trimesh) -> np.ndarray:
    """(F, 4) [n, d] of the mesh's convex hull faces (outward unit n): a point p is inside when n . p <= d for all."""
    hull = mesh.convex_hull
    n = np.asarray(hull.face_normals, dtype=np.float64)
    d = np.einsum("fi,fi->f", n, np.asarray(hull.triangles_center, dtype=np.float64))
    return np.c_[n, d]


def save_known_objects(objects: list[KnownObject] | tuple[KnownObject, ...], capture_dir: str | os.PathLike[str]) -> Path:
    """Write `objects/objects.json` and one binary PLY per object under `capture_dir`, atomically."""
    folder = Path(capture_dir) / OBJECTS_DIR
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise KnownObjectsError(f"{folder}: duplicate object names {names}")
    entries: list[dict[str, Any]] = []
    for obj in objects:
        data = obj.mesh_obj.export(file_type="ply")
        write_bytes_atomic(folder / f"{obj.name}.ply", data if isinstance(data, bytes) else data.encode())
        entries.append(
            {"name": obj.name, "category": obj.category, "fixed": obj.fixed, "mesh": f"{obj.name}.ply", "T_world_obj": obj.T_world_obj.tolist()}
        )
    return write_json_atomic(folder / OBJECTS_FILE, {"format": OBJECTS_FORMAT, "version": 1, "objects": entries})


def load_known_objects(capture_dir: str | os.PathLike[str]) -> tuple[KnownObject, ...]:
    """The known objects of a capture; an empty tuple when it has none."""
    folder = Path(capture_dir) / OBJECTS_DIR
    path = folder / OBJECTS_FILE
    if not path.exists():
        return ()
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise KnownObjectsError(f"{path}: cannot read: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != OBJECTS_FORMAT or not isinstance(doc.get("objects"), list):
        raise KnownObjectsError(f"{path}: not a '{OBJECTS_FORMAT}' document with an 'objects' list")
    out = []
    for i, entry in enumerate(doc["objects"]):
        where = f"{path}: objects[{i}]"
        if not isinstance(entry, dict):
            raise KnownObjectsError(f"{where}: must be an object")
        for key in ("name", "category", "mesh", "T_world_obj"):
            if key not in entry:
                raise KnownObjectsError(f"{where}: missing field '{key}'")
        if any(o.name == str(entry["name"]) for o in out):
            raise KnownObjectsError(f"{where}: duplicate object name '{entry['name']}'")
        mesh_path = folder / str(entry["mesh"])
        try:
            mesh = trimesh.load(io.BytesIO(mesh_path.read_bytes()), file_type=mesh_path.suffix.lstrip(".") or "ply", force="mesh", process=False)
        except (OSError, ValueError) as exc:
            raise KnownObjectsError(f"{where}: cannot read mesh {mesh_path}: {exc}") from None
        try:
            T = np.array(entry["T_world_obj"], dtype=np.float64)
        except (TypeError, ValueError):
            raise KnownObjectsError(f"{where}: field 'T_world_obj' is not a 4x4 matrix of numbers") from None
        try:
            out.append(KnownObject(str(entry["name"]), str(entry["category"]), mesh, T, bool(entry.get("fixed", False))))
        except KnownObjectsError as exc:
            raise KnownObjectsError(f"{where}: {exc}") from None
    return tuple(out)
