"""Builders of convex pieces for common shape elements: walls of revolution, handles, blobs.

Concave objects (a mug, a bowl, a bin) are made of many convex pieces so MuJoCo's convex
collision is right: a wall of revolution is a ring of trapezoidal prisms per profile segment.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from zerodex.sim.objects.pieces import (
    IDENTITY_QUAT_WXYZ,
    GeomPiece,
    quat_wxyz_about_z,
    quat_wxyz_from_z_to,
)

Rgba = tuple[float, float, float, float]


def mesh_piece(vertices_obj, part: str, rgba: Rgba, **kw) -> GeomPiece:
    """A convex-mesh piece from (V, 3) object-frame vertices (MuJoCo uses their convex hull)."""
    v = np.asarray(vertices_obj, dtype=float)
    c = v.mean(axis=0)
    return GeomPiece(
        kind="mesh", size=(), pos_obj=tuple(float(x) for x in c), quat_obj_wxyz=IDENTITY_QUAT_WXYZ,
        part=part, rgba=tuple(rgba), vertices_obj=v, **kw,
    )


def box_piece(center, half_sizes, part: str, rgba: Rgba, yaw_rad: float = 0.0, quat_wxyz=None, **kw) -> GeomPiece:
    """A box with half-sizes (hx, hy, hz) centred at `center`, turned by `yaw_rad` about z."""
    q = quat_wxyz if quat_wxyz is not None else quat_wxyz_about_z(yaw_rad)
    return GeomPiece(
        kind="box", size=tuple(float(h) for h in half_sizes), pos_obj=tuple(float(x) for x in center),
        quat_obj_wxyz=tuple(float(x) for x in q), part=part, rgba=tuple(rgba), **kw,
    )


def sphere_piece(center, radius: float, part: str, rgba: Rgba, **kw) -> GeomPiece:
    """A sphere of `radius` at `center`."""
    return GeomPiece(
        kind="sphere", size=(float(radius),), pos_obj=tuple(float(x) for x in center),
        quat_obj_wxyz=IDENTITY_QUAT_WXYZ, part=part, rgba=tuple(rgba), **kw,
    )


def ellipsoid_piece(center, radii, part: str, rgba: Rgba, **kw) -> GeomPiece:
    """An axis-aligned ellipsoid with semi-axes `radii` at `center`."""
    return GeomPiece(
        kind="ellipsoid", size=tuple(float(r) for r in radii), pos_obj=tuple(float(x) for x in center),
        quat_obj_wxyz=IDENTITY_QUAT_WXYZ, part=part, rgba=tuple(rgba), **kw,
    )


def _segment_piece(kind: str, p0, p1, radius: float, part: str, rgba: Rgba, **kw) -> GeomPiece:
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    d = p1 - p0
    length = float(np.linalg.norm(d))
    return GeomPiece(
        kind=kind, size=(float(radius), length / 2.0), pos_obj=tuple(float(x) for x in (p0 + p1) / 2),
        quat_obj_wxyz=quat_wxyz_from_z_to(d), part=part, rgba=tuple(rgba), **kw,
    )


def capsule_between(p0, p1, radius: float, part: str, rgba: Rgba, **kw) -> GeomPiece:
    """A capsule whose axis runs from p0 to p1 (hemispherical caps beyond both ends)."""
    return _segment_piece("capsule", p0, p1, radius, part, rgba, **kw)


def cylinder_between(p0, p1, radius: float, part: str, rgba: Rgba, **kw) -> GeomPiece:
    """A cylinder whose flat ends are centred on p0 and p1."""
    return _segment_piece("cylinder", p0, p1, radius, part, rgba, **kw)


def disc_piece(z_bottom: float, z_top: float, radius: float, part: str, rgba: Rgba, center_xy=(0.0, 0.0), **kw) -> GeomPiece:
    """A vertical cylinder (a disc or a post) between heights z_bottom and z_top."""
    x, y = center_xy
    return cylinder_between((x, y, z_bottom), (x, y, z_top), radius, part, rgba, **kw)


def revolved_wall(
    profile_rz: Sequence[tuple[float, float]],
    thickness_m: float,
    n_sectors: int,
    part_of: Callable[[float, int], str],
    rgba: Rgba,
    inward: bool = True,
    **kw,
) -> list[GeomPiece]:
    """A thin wall of revolution about the z axis as convex trapezoidal-prism sectors.

    profile_rz: (r, z) points of the wall's outer surface from bottom to top (if `inward`) or
    of its inner surface (if not); the wall extends `thickness_m` radially inwards / outwards.
    Each profile segment gives one ring of `n_sectors` pieces; part_of(angle_mid_rad,
    ring_index) names the part of each sector. Adjacent sectors share faces: no gaps.
    """
    pieces = []
    prof = [(float(r), float(z)) for r, z in profile_rz]
    angles = np.linspace(0.0, 2.0 * np.pi, n_sectors + 1)
    for k in range(len(prof) - 1):
        (r0, z0), (r1, z1) = prof[k], prof[k + 1]
        sign = -1.0 if inward else 1.0
        radii = ((r0, z0), (r1, z1), (r0 + sign * thickness_m, z0), (r1 + sign * thickness_m, z1))
        for j in range(n_sectors):
            a0, a1 = angles[j], angles[j + 1]
            verts = []
            for a in (a0, a1):
                c, s = np.cos(a), np.sin(a)
                for r, z in radii:
                    verts.append((r * c, r * s, z))
            pieces.append(mesh_piece(verts, part_of(0.5 * (a0 + a1), k), rgba, **kw))
    return pieces


def solid_of_revolution(profile_rz: Sequence[tuple[float, float]], n_sectors: int, part: str, rgba: Rgba, **kw) -> GeomPiece:
    """One convex piece: the convex hull of a profile (r, z) revolved about the z axis."""
    angles = np.linspace(0.0, 2.0 * np.pi, n_sectors, endpoint=False)
    verts = []
    for r, z in profile_rz:
        if r <= 1e-9:
            verts.append((0.0, 0.0, z))
            continue
        for a in angles:
            verts.append((r * np.cos(a), r * np.sin(a), z))
    return mesh_piece(verts, part, rgba, **kw)


def capsule_chain(points, radius: float, part_of: Callable[[int], str], rgba: Rgba, **kw) -> list[GeomPiece]:
    """Capsules along a polyline of points; part_of(segment_index) names each segment's part."""
    pts = [np.asarray(p, dtype=float) for p in points]
    return [capsule_between(pts[i], pts[i + 1], radius, part_of(i), rgba, **kw) for i in range(len(pts) - 1)]


def arc_points(center, radius: float, u_axis, v_axis, a0_rad: float, a1_rad: float, n: int) -> list[np.ndarray]:
    """n points on the circular arc center + radius (cos a u + sin a v), a from a0 to a1."""
    c, u, v = (np.asarray(x, dtype=float) for x in (center, u_axis, v_axis))
    return [c + radius * (np.cos(a) * u + np.sin(a) * v) for a in np.linspace(a0_rad, a1_rad, n)]


def lumpy_blob_vertices(rng: np.random.Generator, radii, center, n_points: int = 40, roughness: float = 0.25) -> np.ndarray:
    """(n_points, 3) points of a randomly dented ellipsoid (a crumpled shape); convex hull is used."""
    d = rng.normal(size=(n_points, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    scale = 1.0 - roughness * rng.random(n_points)
    return np.asarray(center, dtype=float) + d * np.asarray(radii, dtype=float) * scale[:, None]


def angle_within(angle_rad: float, center_rad: float, half_width_rad: float) -> bool:
    """Whether `angle_rad` lies within `half_width_rad` of `center_rad` on the circle."""
    d = (angle_rad - center_rad + np.pi) % (2.0 * np.pi) - np.pi
    return abs(d) <= half_width_rad
