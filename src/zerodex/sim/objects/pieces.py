"""Convex collision pieces of an object: one MuJoCo geom each, with its triangle mesh and extent.

A piece is a MuJoCo primitive (box, sphere, capsule, cylinder, ellipsoid) or a small convex mesh,
posed in the object frame and labelled with the semantic part it belongs to.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from zerodex.geometry import se3
from zerodex.geometry.se3 import quat_wxyz_to_matrix
from zerodex.sim.objects.errors import ObjectLibraryError

PIECE_KINDS = ("box", "sphere", "capsule", "cylinder", "ellipsoid", "mesh")
_SIZE_LEN = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2, "ellipsoid": 3, "mesh": 0}
IDENTITY_QUAT_WXYZ = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class GeomPiece:
    """One convex piece of an object, in MuJoCo size semantics, posed in the object frame.

    size: box (hx, hy, hz) half-sizes; sphere (r,); capsule and cylinder (r, half_length) along
    the piece's z axis; ellipsoid (rx, ry, rz); mesh ().
    For kind "mesh", `vertices_obj` (V, 3) are given directly in the object frame (MuJoCo takes
    the convex hull); `pos_obj` is then their centroid (for information) and the quaternion is
    the identity, so the geom goes at the body origin with an identity pose.
    extra_parts: further semantic parts this piece also belongs to (a fruit is both its `body`
    and its `grasp` area); the geom is named after `part`, the primary one.
    density_scale: density relative to the object's other pieces (a steel hammer head vs. its
    wooden handle); masses are split by volume times this factor.
    """

    kind: str
    size: tuple[float, ...]
    pos_obj: tuple[float, float, float]
    quat_obj_wxyz: tuple[float, float, float, float]
    part: str
    rgba: tuple[float, float, float, float]
    vertices_obj: np.ndarray | None = None
    extra_parts: tuple[str, ...] = ()
    density_scale: float = 1.0
    _mesh_cache: list = field(default_factory=list, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in PIECE_KINDS:
            raise ObjectLibraryError(f"GeomPiece: kind {self.kind!r} is not one of {PIECE_KINDS}")
        if len(self.size) != _SIZE_LEN[self.kind]:
            raise ObjectLibraryError(
                f"GeomPiece: kind {self.kind!r} takes {_SIZE_LEN[self.kind]} size values, "
                f"got {self.size!r}"
            )
        if any(not np.isfinite(s) or s <= 0.0 for s in self.size):
            raise ObjectLibraryError(f"GeomPiece ({self.part}): sizes must be > 0, got {self.size!r}")
        q = np.asarray(self.quat_obj_wxyz, dtype=float)
        if q.shape != (4,) or abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise ObjectLibraryError(
                f"GeomPiece ({self.part}): quat_obj_wxyz must be a unit quaternion, got {self.quat_obj_wxyz!r}"
            )
        if self.kind == "mesh":
            if self.vertices_obj is None:
                raise ObjectLibraryError(f"GeomPiece ({self.part}): kind 'mesh' needs vertices_obj")
            v = np.array(self.vertices_obj, dtype=np.float64)
            if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4:
                raise ObjectLibraryError(
                    f"GeomPiece ({self.part}): vertices_obj must be (V>=4, 3), got {v.shape}"
                )
            v.setflags(write=False)
            object.__setattr__(self, "vertices_obj", v)
        if self.density_scale <= 0.0:
            raise ObjectLibraryError(
                f"GeomPiece ({self.part}): density_scale must be > 0, got {self.density_scale}"
            )

    @property
    def parts(self) -> tuple[str, ...]:
        """Every semantic part this piece belongs to, the primary one first."""
        return (self.part, *self.extra_parts)

    def mesh_obj(self) -> trimesh.Trimesh:
        """Watertight triangle mesh of this piece in the object frame (cached; do not modify)."""
        if not self._mesh_cache:
            self._mesh_cache.append(_piece_mesh_obj(self))
        return self._mesh_cache[0]

    def lowest_z_obj(self) -> float:
        """Exact lowest z of the piece in the object frame (its support height on a plane)."""
        if self.kind == "mesh":
            return float(np.min(self.vertices_obj[:, 2]))
        R = quat_wxyz_to_matrix(self.quat_obj_wxyz)
        z = float(self.pos_obj[2])
        s = self.size
        if self.kind == "sphere":
            return z - s[0]
        if self.kind == "box":
            return z - float(np.sum(np.abs(R[2, :]) * np.asarray(s)))
        if self.kind == "ellipsoid":
            return z - float(np.sqrt(np.sum((R[2, :] * np.asarray(s)) ** 2)))
        axis_z = R[2, 2]
        if self.kind == "capsule":
            return z - abs(axis_z) * s[1] - s[0]
        # cylinder: lowest point of the end disc that lies lower
        return z - abs(axis_z) * s[1] - s[0] * float(np.sqrt(max(0.0, 1.0 - axis_z**2)))


def quat_wxyz_from_z_to(direction) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of the shortest rotation taking +z onto `direction` (see geometry.se3)."""
    return _as_tuple(se3.quat_wxyz_from_z_to(direction))


def quat_wxyz_about_z(angle_rad: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation by `angle_rad` about +z."""
    return _as_tuple(se3.quat_wxyz_about_z(angle_rad))


def quat_wxyz_multiply(q1, q2) -> tuple[float, float, float, float]:
    """Hamilton product q1 * q2 of two (w, x, y, z) quaternions (apply q2 first, then q1)."""
    return _as_tuple(se3.quat_wxyz_multiply(q1, q2))


def _as_tuple(q: np.ndarray) -> tuple[float, float, float, float]:
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))



def _piece_mesh_obj(piece: GeomPiece) -> trimesh.Trimesh:
    s = piece.size
    if piece.kind == "mesh":
        return trimesh.convex.convex_hull(np.asarray(piece.vertices_obj))
    if piece.kind == "box":
        local = trimesh.creation.box(extents=[2 * s[0], 2 * s[1], 2 * s[2]])
    elif piece.kind == "sphere":
        local = trimesh.creation.icosphere(subdivisions=2, radius=s[0])
    elif piece.kind == "ellipsoid":
        local = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        local.apply_scale(np.asarray(s))
    elif piece.kind == "capsule":
        local = trimesh.creation.capsule(height=2 * s[1], radius=s[0], count=[16, 16])
    else:
        local = trimesh.creation.cylinder(radius=s[0], height=2 * s[1], sections=24)
    T = np.eye(4)
    T[:3, :3] = quat_wxyz_to_matrix(piece.quat_obj_wxyz)
    T[:3, 3] = piece.pos_obj
    local.apply_transform(T)
    return local
