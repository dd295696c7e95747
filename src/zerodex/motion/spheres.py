"""Batched collision checks of a sphere-approximated arm against primitive obstacles, in numpy.

The fast path of transit planning where the robot comes as spheres (fitted to its collision
hulls, `fit_spheres`, or read from a "spherized" URDF) and the obstacles are boxes, cylinders
and spheres: forward kinematics of many configurations at once, sphere centres in the world,
closed-form signed distances to the primitives, and sphere-sphere self-collision for the link
pairs that may collide. Checks are hierarchical: a bounding sphere per link first, the link's
own spheres only where its bounding sphere comes close (to an obstacle or to the bounding sphere
of a link it may collide with).

Links joined by fixed joints share their moving ancestor's frame, so forward kinematics costs
one rotation per revolute joint.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from zerodex.motion.errors import MotionError


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _origin(el: ET.Element | None) -> np.ndarray:
    T = np.eye(4)
    if el is not None:
        T[:3, :3] = _rpy_matrix([float(v) for v in (el.get("rpy") or "0 0 0").split()])
        T[:3, 3] = [float(v) for v in (el.get("xyz") or "0 0 0").split()]
    return T


@dataclass(frozen=True)
class UrdfChain:
    """The kinematic tree of a URDF: every link's pose in its moving frame.

    frames: one per revolute joint named in `joint_names` (in topological order), plus frame 0,
    the root; frame f > 0 has parent frame `frame_parent[f]`, the fixed transform `T_fixed[f]`
    from the parent frame to the joint, its unit `axis` and configuration index `q_index[f]`.
    A link sits in frame `link_frame[name]` at `T_frame_link[name]`.
    """

    joint_names: tuple[str, ...]
    frame_parent: np.ndarray
    T_fixed: np.ndarray
    axis: np.ndarray
    q_index: np.ndarray
    link_frame: Mapping[str, int]
    T_frame_link: Mapping[str, np.ndarray]
    lower_rad: np.ndarray
    upper_rad: np.ndarray
    parent_link: Mapping[str, str]

    @classmethod
    def from_urdf(cls, urdf_path: Path, joint_names: Sequence[str]) -> "UrdfChain":
        try:
            root = ET.parse(str(urdf_path)).getroot()
        except (ET.ParseError, OSError) as exc:
            raise MotionError(f"{urdf_path}: cannot read the URDF: {exc}") from exc
        links = [el.get("name") for el in root.findall("link")]
        by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
        roots = [n for n in links if n not in by_child]
        if len(roots) != 1:
            raise MotionError(f"{urdf_path}: expected one root link, got {roots}")
        children: dict[str, list[str]] = {}
        for child, j in by_child.items():
            children.setdefault(j.find("parent").get("link"), []).append(child)
        jpos = {n: k for k, n in enumerate(joint_names)}
        frame_parent, T_fixed, axis, q_index = [-1], [np.eye(4)], [np.zeros(3)], [-1]
        lower, upper = np.zeros(len(joint_names)), np.zeros(len(joint_names))
        link_frame, T_frame_link, parent_link = {roots[0]: 0}, {roots[0]: np.eye(4)}, {}
        frontier = [roots[0]]
        while frontier:
            name = frontier.pop(0)
            for child in children.get(name, []):
                j = by_child[child]
                parent_link[child] = name
                T = T_frame_link[name] @ _origin(j.find("origin"))
                kind, jname = j.get("type"), j.get("name")
                if kind in ("revolute", "continuous") and jname in jpos:
                    ax_el = j.find("axis")
                    ax = np.array([float(v) for v in (ax_el.get("xyz") if ax_el is not None else "1 0 0").split()])
                    frame_parent.append(link_frame[name])
                    T_fixed.append(T)
                    axis.append(ax / np.linalg.norm(ax))
                    q_index.append(jpos[jname])
                    lim = j.find("limit")
                    if kind == "continuous" or lim is None:
                        lower[jpos[jname]], upper[jpos[jname]] = -math.pi, math.pi
                    else:
                        lower[jpos[jname]], upper[jpos[jname]] = float(lim.get("lower", 0)), float(lim.get("upper", 0))
                    link_frame[child], T_frame_link[child] = len(frame_parent) - 1, np.eye(4)
                elif kind == "fixed" or (kind in ("revolute", "continuous") and jname not in jpos):
                    link_frame[child], T_frame_link[child] = link_frame[name], T  # held at 0
                else:
                    raise MotionError(f"{urdf_path}: joint {jname!r} of type {kind!r} is not supported")
                frontier.append(child)
        found = {int(k) for k in q_index if k >= 0}
        if found != set(range(len(joint_names))):
            missing = [n for n in joint_names if jpos[n] not in found]
            raise MotionError(f"{urdf_path}: no revolute joints {missing}")
        return cls(tuple(joint_names), np.array(frame_parent), np.array(T_fixed), np.array(axis), np.array(q_index),
                   link_frame, T_frame_link, lower, upper, parent_link)

    def frame_poses(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (B, F, 3, 3) and positions (B, F, 3) of the frames for (B, J).

        Written with one BLAS product per constant transform and elementwise column updates for
        the joint rotations (numpy's stacked 3x3 matmul is slow on small batches)."""
        q = np.atleast_2d(np.asarray(q_rad, dtype=np.float64))
        B, F = q.shape[0], len(self.frame_parent)
        R = np.empty((B, F, 3, 3))
        p = np.empty((B, F, 3))
        R[:, 0], p[:, 0] = np.eye(3), 0.0
        cq, sq = np.cos(q), np.sin(q)
        for f in range(1, F):
            k, par = self.q_index[f], self.frame_parent[f]
            Rp = R[:, par].reshape(B * 3, 3)
            p[:, f] = p[:, par] + (Rp @ self.T_fixed[f, :3, 3]).reshape(B, 3)
            M = (Rp @ self.T_fixed[f, :3, :3]).reshape(B, 3, 3)
            ax = self.axis[f]
            c, s = cq[:, k:k + 1], sq[:, k:k + 1]
            if ax[0] == 0.0 and ax[1] == 0.0:
                s = s * np.sign(ax[2])
                R[:, f, :, 0] = M[:, :, 0] * c + M[:, :, 1] * s
                R[:, f, :, 1] = M[:, :, 1] * c - M[:, :, 0] * s
                R[:, f, :, 2] = M[:, :, 2]
            else:
                Rq = _axis_rotations(ax, q[:, k])
                R[:, f] = M[:, :, 0, None] * Rq[:, None, 0] + M[:, :, 1, None] * Rq[:, None, 1] + M[:, :, 2, None] * Rq[:, None, 2]
        return R, p

    def link_poses(self, q_rad: np.ndarray, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (B, n, 3, 3) and positions (B, n, 3) of the named links."""
        R, p = self.frame_poses(q_rad)
        fr = [self.link_frame[n] for n in names]
        T = np.array([self.T_frame_link[n] for n in names])
        return R[:, fr] @ T[:, :3, :3], p[:, fr] + np.einsum("bnij,nj->bni", R[:, fr], T[:, :3, 3])


def _rotate_T(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T v for rotations R (..., 3, 3) and vectors v (..., 3), elementwise (faster than einsum
    on small batches)."""
    return v[..., 0:1] * R[..., 0, :] + v[..., 1:2] * R[..., 1, :] + v[..., 2:3] * R[..., 2, :]


def _rotate(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R v for rotations R (..., 3, 3) and vectors v (..., 3)."""
    return v[..., 0:1] * R[..., :, 0] + v[..., 1:2] * R[..., :, 1] + v[..., 2:3] * R[..., :, 2]


def _axis_rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (B, 3, 3) by `angle` (B,) about the unit `axis` (Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    if axis[0] == 0.0 and axis[1] == 0.0:
        out = np.zeros((len(angle), 3, 3))
        sz = s * np.sign(axis[2])
        out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -sz, sz, c, 1.0
        return out
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s[:, None, None] * K + (1 - c)[:, None, None] * (K @ K)


def urdf_spheres(urdf_path: Path) -> dict[str, list[tuple[np.ndarray, float]]]:
    """The `<collision><sphere>` elements of a URDF: {link: [(centre in the link frame, radius)]}."""
    root = ET.parse(str(urdf_path)).getroot()
    out: dict[str, list[tuple[np.ndarray, float]]] = {}
    for link in root.findall("link"):
        for col in link.findall("collision"):
            sph = col.find("geometry/sphere")
            if sph is not None:
                out.setdefault(link.get("name"), []).append((_origin(col.find("origin"))[:3, 3], float(sph.get("radius"))))
    return out


def fit_spheres(surface: np.ndarray, interior: np.ndarray, count: int, rng: np.random.Generator,
                iterations: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """Spheres (centres (K, 3), radii (K,)) whose union covers the `surface` points: centres by
    k-means over `interior` points of the body, each radius the distance to the farthest surface
    point that lies nearest to its centre."""
    count = max(1, min(count, len(interior)))
    centers = interior[rng.choice(len(interior), count, replace=False)].copy()
    for _ in range(iterations):
        near = np.argmin(np.linalg.norm(interior[:, None] - centers, axis=-1), axis=1)
        for k in range(count):
            sel = interior[near == k]
            if len(sel):
                centers[k] = sel.mean(axis=0)
    near = np.argmin(np.linalg.norm(surface[:, None] - centers, axis=-1), axis=1)
    radii = np.array([float(np.max(np.linalg.norm(surface[near == k] - centers[k], axis=1))) if np.any(near == k) else 0.0
                      for k in range(count)])
    keep = radii > 0
    return centers[keep], radii[keep]


@dataclass(frozen=True)
class Obstacles:
    """Primitive obstacles by kind: boxes (centre, world-from-box rotation, half extents),
    cylinders (centre, rotation, radius, half height; axis local z), spheres (centre, radius).
    An obstacle's index runs over boxes, then cylinders, then spheres."""

    box_center: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    box_R: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    box_half: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cyl_center: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cyl_R: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    cyl_radius: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cyl_half_height: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sph_center: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sph_radius: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def count(self) -> int:
        return len(self.box_half) + len(self.cyl_radius) + len(self.sph_radius)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (N, 3) and radii (N,) of spheres around each obstacle."""
        c = np.concatenate([self.box_center, self.cyl_center, self.sph_center]).reshape(-1, 3)
        r = np.concatenate([np.linalg.norm(self.box_half, axis=1), np.hypot(self.cyl_radius, self.cyl_half_height),
                            self.sph_radius])
        return c, r

    def distance_at(self, points: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Signed distance of every point (..., 3) to obstacle n (...) (same leading shape)."""
        shape = n.shape
        pts, n = points.reshape(-1, 3), n.reshape(-1)
        return self.distance_each(pts[:, None], n)[:, 0].reshape(shape)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distances (..., N) of points (..., 3) to every obstacle: negative inside."""
        return np.concatenate([box_distance(points, self.box_center, self.box_R, self.box_half),
                               cylinder_distance(points, self.cyl_center, self.cyl_R, self.cyl_radius, self.cyl_half_height),
                               sphere_distance(points, self.sph_center, self.sph_radius)], axis=-1)

    def distance_each(self, points: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Signed distance (K, M) of points (K, M, 3) to obstacle n[k] each."""
        nb, nc = len(self.box_half), len(self.cyl_radius)
        out = np.empty(points.shape[:2])
        sel = n < nb
        if np.any(sel):
            j = n[sel]
            local = _rotate_T(self.box_R[j][:, None], points[sel] - self.box_center[j][:, None])
            d = np.abs(local) - self.box_half[j][:, None]
            out[sel] = np.sqrt(np.sum(np.maximum(d, 0.0) ** 2, axis=-1)) + np.minimum(np.max(d, axis=-1), 0.0)
        sel = (n >= nb) & (n < nb + nc)
        if np.any(sel):
            j = n[sel] - nb
            local = _rotate_T(self.cyl_R[j][:, None], points[sel] - self.cyl_center[j][:, None])
            dr = np.sqrt(local[..., 0] ** 2 + local[..., 1] ** 2) - self.cyl_radius[j][:, None]
            dz = np.abs(local[..., 2]) - self.cyl_half_height[j][:, None]
            out[sel] = np.sqrt(np.maximum(dr, 0.0) ** 2 + np.maximum(dz, 0.0) ** 2) + np.minimum(np.maximum(dr, dz), 0.0)
        sel = n >= nb + nc
        if np.any(sel):
            j = n[sel] - nb - nc
            out[sel] = np.linalg.norm(points[sel] - self.sph_center[j][:, None], axis=-1) - self.sph_radius[j][:, None]
        return out


def box_distance(points: np.ndarray, center: np.ndarray, R: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance (..., N) from points (..., 3) to N boxes."""
    if len(half) == 0:
        return np.zeros(points.shape[:-1] + (0,))
    local = _rotate_T(R, points[..., None, :] - center)
    d = np.abs(local) - half
    return np.sqrt(np.sum(np.maximum(d, 0.0) ** 2, axis=-1)) + np.minimum(np.max(d, axis=-1), 0.0)


def cylinder_distance(points: np.ndarray, center: np.ndarray, R: np.ndarray, radius: np.ndarray,
                      half_height: np.ndarray) -> np.ndarray:
    """Signed distance (..., N) from points (..., 3) to N cylinders (axis: local z)."""
    if len(radius) == 0:
        return np.zeros(points.shape[:-1] + (0,))
    local = _rotate_T(R, points[..., None, :] - center)
    dr = np.sqrt(local[..., 0] ** 2 + local[..., 1] ** 2) - radius
    dz = np.abs(local[..., 2]) - half_height
    return np.sqrt(np.maximum(dr, 0.0) ** 2 + np.maximum(dz, 0.0) ** 2) + np.minimum(np.maximum(dr, dz), 0.0)


def sphere_distance(points: np.ndarray, center: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Signed distance (..., N) from points (..., 3) to N spheres."""
    if len(radius) == 0:
        return np.zeros(points.shape[:-1] + (0,))
    return np.linalg.norm(points[..., None, :] - center, axis=-1) - radius


CHUNK = 64
"""Configurations evaluated per array pass by `SphereChecker.valid`."""


class SphereChecker:
    """Validity of many configurations at once: within the joint limits, no robot sphere closer
    than `margin_m` to an obstacle, no two spheres of a self-colliding link pair overlapping.

    spheres: {link: [(centre in the link frame, radius)]}; self_pairs: the link pairs that may
    collide (adjacent links and the SRDF's disabled pairs are left out by the caller);
    static_links: links that never move, left out of the obstacle checks (check them once).
    """

    def __init__(self, chain: UrdfChain, spheres: Mapping[str, Sequence[tuple[np.ndarray, float]]],
                 obstacles: Obstacles, margin_m: float = 0.0, self_pairs: Sequence[tuple[str, str]] = (),
                 static_links: Sequence[str] = ()):
        self.chain, self.obstacles, self.margin_m = chain, obstacles, float(margin_m)
        self.count = 0
        self.links = tuple(n for n in spheres if spheres[n])
        frame, center, radius, group = [], [], [], []
        for g, name in enumerate(self.links):
            if name not in chain.link_frame:
                raise MotionError(f"spheres for an unknown link {name!r}")
            T = chain.T_frame_link[name]
            for c, r in spheres[name]:
                frame.append(chain.link_frame[name])
                center.append(T[:3, :3] @ np.asarray(c, float) + T[:3, 3])
                radius.append(float(r))
                group.append(g)
        self.sphere_frame, self.sphere_center = np.array(frame), np.array(center)
        self.sphere_radius, self.sphere_group = np.array(radius), np.array(group)
        G, S = len(self.links), len(radius)
        members = [np.flatnonzero(self.sphere_group == g) for g in range(G)]
        # Bounding sphere of each link (about its spheres' centroid), as one more "sphere" row.
        self._bound_c = np.array([self.sphere_center[m].mean(axis=0) for m in members])
        self._bound_r = np.array([float(np.max(np.linalg.norm(self.sphere_center[m] - self._bound_c[g], axis=1)
                                                + self.sphere_radius[m])) for g, m in enumerate(members)])
        self._bound_frame = np.array([self.sphere_frame[m[0]] for m in members])
        width = max(len(m) for m in members)
        # Padded member tables: local centres (G, M, 3) and radii (G, M); pads never collide.
        self._member_c = np.zeros((G, width, 3))
        self._member_r = np.full((G, width), -np.inf)
        for g, m in enumerate(members):
            self._member_c[g, :len(m)] = self.sphere_center[m]
            self._member_r[g, :len(m)] = self.sphere_radius[m]
        static = set(static_links)
        self._moving = np.array([g for g, n in enumerate(self.links) if n not in static], dtype=int)
        index = {n: g for g, n in enumerate(self.links)}
        pairs = sorted({tuple(sorted((index[a], index[b]))) for a, b in self_pairs if a in index and b in index and a != b})
        self._pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        self._obstacle_bounds = obstacles.bounds()

    def centers(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World centres of the spheres (B, S, 3) and of the links' bounding spheres (B, G, 3)."""
        R, p = self.chain.frame_poses(q_rad)
        c = p[:, self.sphere_frame] + _rotate(R[:, self.sphere_frame], self.sphere_center)
        bc = p[:, self._bound_frame] + _rotate(R[:, self._bound_frame], self._bound_c)
        return c, bc

    def valid(self, q_rad: np.ndarray) -> np.ndarray:
        """(B,) bool for configurations (B, J), evaluated in chunks of CHUNK (small arrays stay
        in cache)."""
        q = np.atleast_2d(np.asarray(q_rad, dtype=np.float64))
        self.count += len(q)
        ok = np.all((q >= self.chain.lower_rad) & (q <= self.chain.upper_rad), axis=1)
        for lo in range(0, len(q), CHUNK):
            sel = lo + np.flatnonzero(ok[lo:lo + CHUNK])
            if len(sel) == 0:
                continue
            R, p = self.chain.frame_poses(q[sel])
            bf = self._bound_frame
            bc = p[:, bf] + _rotate(R[:, bf], self._bound_c)
            bad = self._obstacle_hits(R, p, bc) | self._self_hits(R, p, bc)
            ok[sel[bad]] = False
        return ok

    def _members(self, R: np.ndarray, p: np.ndarray, b: np.ndarray, g: np.ndarray) -> np.ndarray:
        """World centres (K, M, 3) of link g[k]'s spheres in configuration b[k]."""
        f = self._bound_frame[g]
        return p[b, f][:, None] + _rotate(R[b, f][:, None], self._member_c[g])

    def _obstacle_hits(self, R: np.ndarray, p: np.ndarray, bc: np.ndarray) -> np.ndarray:
        hit = np.zeros(len(bc), dtype=bool)
        if self.obstacles.count == 0 or len(self._moving) == 0:
            return hit
        mv = self._moving
        # Candidate (link, obstacle) pairs for the whole chunk: the obstacle's bounding sphere
        # near the box around the link's bounding-sphere centres over the chunk.
        lo, hi = bc[:, mv].min(axis=0), bc[:, mv].max(axis=0)                        # (Gm, 3)
        oc, orad = self._obstacle_bounds
        gap = np.linalg.norm(np.maximum(np.maximum(lo[:, None] - oc, oc - hi[:, None]), 0.0), axis=-1)
        gi, ni = np.nonzero(gap < self._bound_r[mv][:, None] + orad + self.margin_m)   # (P,)
        if len(gi) == 0:
            return hit
        sd = self.obstacles.distance_at(bc[:, mv[gi]], np.broadcast_to(ni, (len(bc), len(ni))))  # (B, P)
        b, k = np.nonzero(sd < self._bound_r[mv[gi]] + self.margin_m)
        if len(b) == 0:
            return hit
        g, n = mv[gi[k]], ni[k]
        d = self.obstacles.distance_each(self._members(R, p, b, g), n)               # (K, M)
        bad = np.any(d < self._member_r[g] + self.margin_m, axis=1)
        hit[b[bad]] = True
        return hit

    def _self_hits(self, R: np.ndarray, p: np.ndarray, bc: np.ndarray) -> np.ndarray:
        hit = np.zeros(len(bc), dtype=bool)
        if len(self._pairs) == 0:
            return hit
        a, e = self._pairs[:, 0], self._pairs[:, 1]
        gap = np.linalg.norm(bc[:, a] - bc[:, e], axis=-1) - self._bound_r[a] - self._bound_r[e]
        b, k = np.nonzero(gap < 0)
        if len(b) == 0:
            return hit
        ga, ge = a[k], e[k]
        ca, ce = self._members(R, p, b, ga), self._members(R, p, b, ge)              # (K, M, 3)
        d = np.linalg.norm(ca[:, :, None] - ce[:, None], axis=-1) - self._member_r[ga][:, :, None] - self._member_r[ge][:, None]
        hit[b[np.any(d < 0, axis=(1, 2))]] = True
        return hit
