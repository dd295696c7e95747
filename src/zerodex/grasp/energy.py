"""Energy terms of the affordance-aware grasp optimizer, batched over B candidates, with analytic gradients.

A candidate is a palm pose `T_obj_palm` (the palm frame of docs/grasp.md, object frame) and a (6,)
command `q6` (RH56 order). Every term is a function of points on the hand (positions p and outward
normals m, object frame), and its gradient is taken with respect to x = (v, w, q6) in (12,): v the
palm's translation, w a rotation about the object axes through the palm origin (R <- exp([w]x) R),
q6 the command, the convention of `HandModel.point_jacobian`. The chain rule runs backwards through
the kinematic tree (`BatchedHand.backward`): for a hinge with world axis a and anchor r, the gradient
of its angle is a . sum over the points it moves of ((p - r) x dE/dp + m x dE/dm); no (N, 3, 12)
Jacobian is formed.

Signed distance of the object (`ObjectSDF`): the union of its convex pieces, each piece the
intersection of its hull's face planes: sdf_k(p) = max_f (n_f . p - o_f) (exact inside a piece
and outside it in front of a face; below the true distance near an outer edge or corner), sdf(p) =
min_k sdf_k(p). It is tabulated on a grid (`ObjectSDF.build`, 3 mm cells by default) and read by
trilinear interpolation, whose gradient is the interpolant's exact gradient; outside the grid,
sdf(p) = sdf(clamp(p)) + |p - clamp(p)|.

The terms (each (B,); c_g, m_g the contact of group g, S the hand's surface samples, s the proxy's
spheres with centre x_s and radius r_s, o the object's centre, L its size):

- contacts: for each of the G = 6 groups (palm, thumb, index, middle, ring, little) the contact c_g is
  the group's inner contact candidate (`HandModel.contact_points`) with the smallest sdf (the point
  that touches first), m_g its outward normal.
- E_contact = 1/G sum_g rho(sdf(c_g)), rho(d) = sqrt(d^2 + delta^2) - delta, delta = 1 mm (metres).
- E_fc = |sum_g m_g|^2 + |sum_g ((c_g - o) / L) x m_g|^2: DexGraspNet's grasp-matrix criterion with
  unit normal forces along the hand's normals (what the hand pushes with); zero when the unit
  pushes balance in force and torque.
- E_pen = sum_{p in S} max(0, -sdf(p)) (metres): the hand's surface samples inside the object.
- E_table = sum_s max(0, r_s - (x_s,z - z_table)) (metres): the proxy's spheres below the table
  plane z = z_table of the object frame (no table: 0).
- E_self = sum_{(a, b) in P} max(0, r_a + r_b - |x_a - x_b|) (metres): sphere pairs of different
  fingers (palm excluded) that do not overlap at the open hand.
- E_limit = sum_k max(0, q_k - hi_k) + max(0, lo_k - q_k) (rad): the command limits.
- L_aff = w_dist L_dist + w_dir L_dir (w_dist 1.0, w_dir 0.5, gamma 0.2), with r(g) the region
  point nearest to c_g and n_r(g) its outward normal:
  L_dist = 1/G sum_g |c_g - r(g)| (metres), L_dir = 1/G sum_g max(0, 1 - gamma - a_g),
  a_g = -m_g . n_r(g) (1 when the hand's surface faces the region's; the hinge is zero within
  arccos(1 - gamma) = 36.9 degrees of that).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import cKDTree

from zerodex.geometry.surface_sampling import farthest_point_indices
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import COUPLING_GAIN, COUPLING_OFFSET_RAD, HAND_JOINT_NAMES, HandModel, LinkPoints, \
    command_limits_rad
from zerodex.grasp.scene import GraspObject

#: Contact groups, in the order of every (B, G, ...) array here.
GROUPS: tuple[str, ...] = ("palm", "thumb", "index", "middle", "ring", "little")
#: Smoothing of the contact distance's absolute value (m).
CONTACT_DELTA_M = 0.001
#: The paper's affordance loss.
W_DIST, W_DIR, GAMMA = 1.0, 0.5, 0.2
#: Surface samples per link for the penetration term (farthest-point subset of 400 area samples).
SURFACE_PER_PHALANX = 16
SURFACE_ON_PALM = 64
#: Contact candidates kept per link of `HandModel.contact_points` (farthest-point subset).
CONTACTS_PER_LINK = 6
TERMS: tuple[str, ...] = ("contact", "force_closure", "penetration", "table", "self", "limit", "aff_dist", "aff_dir")


# ---- batched kinematics ------------------------------------------------------------------------


def _rodrigues(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by `angle` (...) about unit `axis` (..., 3)."""
    K = _skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _skew(v: np.ndarray) -> np.ndarray:
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1), np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def exp_so3(w: np.ndarray) -> np.ndarray:
    """(B, 3, 3) exp([w]x) of (B, 3) rotation vectors."""
    angle = np.linalg.norm(w, axis=-1)
    axis = w / np.maximum(angle, 1e-12)[..., None]
    return _rodrigues(axis, angle)


@dataclass(frozen=True, eq=False)
class HandPoints:
    """A batch of hand points in the object frame: p (B, N, 3), m (B, N, 3) outward normals."""

    p: np.ndarray
    m: np.ndarray


class BatchedHand:
    """Forward kinematics of `HandModel`'s tree for B candidates at once (numpy), and the backward pass.

    Bodies in the tree's order; each body below the root has at most one hinge (the RH56's 12).
    `forward` equals `mj_kinematics` on the hand-only model (tested to 1e-9 m).
    """

    def __init__(self, hand: HandModel, seed: int = 0) -> None:
        m = hand.model
        self.hand = hand
        self.nbody = m.nbody
        self.parent = m.body_parentid.copy()
        self.body_pos = m.body_pos.copy()
        self.body_R = np.zeros((m.nbody, 3, 3))
        for b in range(m.nbody):
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, m.body_quat[b])
            self.body_R[b] = R.reshape(3, 3)
        joint_index = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n): i for i, n in enumerate(HAND_JOINT_NAMES)}
        self.body_joint = np.full(m.nbody, -1)  # index into the (12,) joint vector
        self.jnt_axis = np.zeros((m.nbody, 3))
        self.jnt_pos = np.zeros((m.nbody, 3))
        for b in range(2, m.nbody):
            if m.body_jntnum[b] > 1:
                raise GraspError(f"batched hand: body {m.body(b).name!r} has {m.body_jntnum[b]} joints (at most 1)")
            if m.body_jntnum[b] == 1:
                j = int(m.body_jntadr[b])
                if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise GraspError(f"batched hand: joint {m.joint(j).name!r} is not a hinge")
                self.body_joint[b] = joint_index[j]
                self.jnt_axis[b] = m.jnt_axis[j]
                self.jnt_pos[b] = m.jnt_pos[j]
        self.root = hand.root_body
        self.T_palm_root = hand._T_palm_root.copy()
        lim = command_limits_rad()
        self.lo, self.hi = lim[:, 0], lim[:, 1]
        # points: contact candidates by group, the surface samples, the sphere proxy
        cp = _subsample(hand.contact_points, CONTACTS_PER_LINK, np.random.default_rng(seed))
        self.contact = cp
        self.contact_group = np.array([GROUPS.index(f) for f in cp.finger])
        self.surface = _surface_samples(hand, np.random.default_rng(seed))
        self.proxy = hand.proxy
        self._self_pairs = None

    # forward ----------------------------------------------------------------------------------

    def forward(self, T_obj_palm: np.ndarray, q6: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Body poses of B candidates: xpos (B, nbody, 3), xmat (B, nbody, 3, 3), and each hinge's
        world axis and anchor (B, nbody, 3) (zero where a body has none)."""
        T = np.asarray(T_obj_palm, dtype=np.float64)
        B = len(T)
        q12 = COUPLING_OFFSET_RAD + np.asarray(q6, dtype=np.float64) @ COUPLING_GAIN.T
        T_root = T @ self.T_palm_root
        xpos = np.zeros((B, self.nbody, 3))
        xmat = np.zeros((B, self.nbody, 3, 3))
        axis = np.zeros((B, self.nbody, 3))
        anchor = np.zeros((B, self.nbody, 3))
        xmat[:, 0] = np.eye(3)
        xpos[:, self.root] = T_root[:, :3, 3]
        xmat[:, self.root] = T_root[:, :3, :3]
        for b in range(self.root + 1, self.nbody):
            par = self.parent[b]
            R = xmat[:, par] @ self.body_R[b]
            p = xpos[:, par] + xmat[:, par] @ self.body_pos[b]
            j = self.body_joint[b]
            if j >= 0:
                a = R @ self.jnt_axis[b]
                r = p + R @ self.jnt_pos[b]
                R = R @ _rodrigues(np.broadcast_to(self.jnt_axis[b], (B, 3)), q12[:, j])
                p = r - R @ self.jnt_pos[b]
                axis[:, b], anchor[:, b] = a, r
            xpos[:, b], xmat[:, b] = p, R
        return xpos, xmat, axis, anchor

    @staticmethod
    def points(xpos: np.ndarray, xmat: np.ndarray, pts: LinkPoints) -> HandPoints:
        B, N = len(xpos), len(pts.body_ids)
        p = np.empty((B, N, 3))
        m = np.empty((B, N, 3))
        for b, lo, hi in _runs(pts.body_ids):
            Rt = xmat[:, b].transpose(0, 2, 1)
            p[:, lo:hi] = xpos[:, b, None] + pts.p_body[lo:hi] @ Rt
            m[:, lo:hi] = pts.n_body[lo:hi] @ Rt
        return HandPoints(p, m)

    @staticmethod
    def sphere_centres(xpos: np.ndarray, xmat: np.ndarray, proxy) -> np.ndarray:
        return BatchedHand.points(xpos, xmat, LinkPoints(proxy.body_ids, proxy.finger, proxy.centers_body,
                                                         np.zeros_like(proxy.centers_body))).p

    # backward ---------------------------------------------------------------------------------

    def backward(self, T_obj_palm: np.ndarray, axis: np.ndarray, anchor: np.ndarray,
                 items: list[tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]]) -> np.ndarray:
        """(B, 12) dE/d(v, w, q6) from per-point gradients.

        items: (body_ids (N,), p (B, N, 3), dE/dp (B, N, 3), and optionally m (B, N, 3), dE/dm (B, N, 3)).
        """
        B = len(T_obj_palm)
        G = np.zeros((B, self.nbody, 3))  # sum of dE/dp on each body
        S = np.zeros((B, self.nbody, 3))  # sum of p x dE/dp + m x dE/dm
        for bodies, p, gp, m, gm in items:
            c = np.cross(p, gp)
            if m is not None:
                c = c + np.cross(m, gm)
            _scatter(G, bodies, gp)
            _scatter(S, bodies, c)
        # subtree sums (children have larger ids than their parents in MuJoCo's order)
        for b in range(self.nbody - 1, self.root, -1):
            G[:, self.parent[b]] += G[:, b]
            S[:, self.parent[b]] += S[:, b]
        out = np.zeros((B, 12))
        p_palm = np.asarray(T_obj_palm)[:, :3, 3]
        Gt, St = G[:, self.root], S[:, self.root]
        out[:, :3] = Gt
        out[:, 3:6] = St - np.cross(p_palm, Gt)
        g12 = np.zeros((B, 12))
        for b in range(self.root + 1, self.nbody):
            j = self.body_joint[b]
            if j >= 0:
                torque = S[:, b] - np.cross(anchor[:, b], G[:, b])
                g12[:, j] = np.einsum("bi,bi->b", axis[:, b], torque)
        out[:, 6:] = g12 @ COUPLING_GAIN
        return out

    def self_pairs(self) -> np.ndarray:
        """(P, 2) sphere index pairs of the self-penetration term: different fingers, palm excluded,
        not overlapping at the open hand."""
        if self._self_pairs is None:
            pr = self.proxy
            xpos, xmat, _, _ = self.forward(np.eye(4)[None], self.lo[None])
            c = self.sphere_centres(xpos, xmat, pr)[0]
            pairs = []
            for a in range(len(pr.radii_m)):
                for b in range(a + 1, len(pr.radii_m)):
                    fa, fb = pr.finger[a], pr.finger[b]
                    if fa == fb or "palm" in (fa, fb):
                        continue
                    if np.linalg.norm(c[a] - c[b]) > pr.radii_m[a] + pr.radii_m[b]:
                        pairs.append((a, b))
            self._self_pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        return self._self_pairs


def _runs(body_ids: np.ndarray) -> list[tuple[int, int, int]]:
    """(body, start, stop) of each run of equal body ids."""
    cuts = np.flatnonzero(np.diff(body_ids)) + 1
    starts = np.concatenate([[0], cuts])
    stops = np.concatenate([cuts, [len(body_ids)]])
    return [(int(body_ids[a]), int(a), int(b)) for a, b in zip(starts, stops)]


def _scatter(out: np.ndarray, bodies: np.ndarray, val: np.ndarray) -> None:
    """out[b, bodies[b, i]] += val[b, i] for (B, N, 3) values; `bodies` (N,) or (B, N)."""
    B, nb = out.shape[:2]
    idx = (np.arange(B)[:, None] * nb + np.broadcast_to(bodies, val.shape[:2])).ravel()
    flat = val.reshape(-1, 3)
    for k in range(3):
        out[..., k] += np.bincount(idx, weights=flat[:, k], minlength=B * nb).reshape(B, nb)


def _subsample(points: LinkPoints, k: int, rng: np.random.Generator) -> LinkPoints:
    """At most `k` points per body, spread by farthest-point sampling (runs of bodies kept in order)."""
    keep = []
    for _, lo, hi in _runs(points.body_ids):
        idx = np.arange(lo, hi)
        if len(idx) > k:
            idx = idx[np.sort(farthest_point_indices(points.p_body[lo:hi], k, rng))]
        keep.append(idx)
    keep = np.concatenate(keep)
    return LinkPoints(points.body_ids[keep], tuple(points.finger[i] for i in keep), points.p_body[keep], points.n_body[keep])


def _surface_samples(hand: HandModel, rng: np.random.Generator) -> LinkPoints:
    """Area samples on every link's collision mesh (body frame), spread by farthest-point sampling."""
    bodies, fingers, ps, ns = [], [], [], []
    for b, mesh in hand.link_meshes.items():
        finger = hand.body_finger[b]
        k = SURFACE_ON_PALM if finger == "palm" else SURFACE_PER_PHALANX
        p, fi = trimesh.sample.sample_surface(mesh, 400 if finger != "palm" else 1200, seed=int(rng.integers(2**31)))
        idx = farthest_point_indices(np.asarray(p), k, rng)
        bodies += [b] * k
        fingers += [finger] * k
        ps.append(np.asarray(p)[idx])
        ns.append(np.asarray(mesh.face_normals)[fi][idx])
    return LinkPoints(np.array(bodies), tuple(fingers), np.concatenate(ps), np.concatenate(ns))


# ---- the object's signed distance ---------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ObjectSDF:
    """Signed distance of a union of convex pieces on a grid (metres; negative inside).

    origin (3,) the first cell's corner, cell_m the spacing, values (nx, ny, nz).
    """

    origin: np.ndarray
    cell_m: float
    values: np.ndarray

    @staticmethod
    def exact(hulls: tuple[trimesh.Trimesh, ...], points: np.ndarray) -> np.ndarray:
        """(N,) min over pieces of max over face planes (the definition in the module docstring)."""
        p = np.asarray(points, dtype=np.float64)
        out = np.full(len(p), np.inf)
        for h in hulls:
            n, o = _planes(h)
            out = np.minimum(out, np.max(p @ n.T - o, axis=1))
        return out

    @classmethod
    def build(cls, obj: GraspObject, cell_m: float = 0.003, margin_m: float = 0.05, band_m: float = 0.03,
              max_cells: int = 600_000) -> "ObjectSDF":
        """Tabulate on the object's bounding box grown by `margin_m`. Each piece is evaluated only
        within `band_m` of its box; cells farther from every piece take the value of the nearest
        evaluated cell plus the distance to it (a Euclidean distance transform)."""
        hulls = obj.hulls_obj
        v = np.concatenate([h.vertices for h in hulls])
        lo, hi = v.min(axis=0) - margin_m, v.max(axis=0) + margin_m
        while np.prod(np.ceil((hi - lo) / cell_m) + 1) > max_cells:
            cell_m *= 1.25
        shape = tuple(int(s) for s in np.ceil((hi - lo) / cell_m) + 1)
        axes = [lo[i] + cell_m * np.arange(shape[i]) for i in range(3)]
        values = np.full(shape, np.inf)
        for h in hulls:
            n, o = _planes(h)
            blo, bhi = h.vertices.min(axis=0) - band_m, h.vertices.max(axis=0) + band_m
            sl = []
            for i in range(3):
                a = np.searchsorted(axes[i], blo[i])
                b = np.searchsorted(axes[i], bhi[i], side="right")
                sl.append(slice(a, b))
            sub = np.stack(np.meshgrid(axes[0][sl[0]], axes[1][sl[1]], axes[2][sl[2]], indexing="ij"), -1).reshape(-1, 3)
            if len(sub) == 0:
                continue
            d = np.max(sub @ n.T - o, axis=1).reshape(values[tuple(sl)].shape)
            values[tuple(sl)] = np.minimum(values[tuple(sl)], d)
        unknown = ~np.isfinite(values)
        if unknown.any():
            dist, idx = ndimage.distance_transform_edt(unknown, return_indices=True)
            values[unknown] = values[tuple(i[unknown] for i in idx)] + dist[unknown] * cell_m
        return cls(lo, float(cell_m), values)

    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances (...) and gradients (..., 3) at points (..., 3)."""
        p = np.asarray(points, dtype=np.float64)
        shape = p.shape[:-1]
        p = p.reshape(-1, 3)
        n = np.array(self.values.shape)
        top = self.origin + self.cell_m * (n - 1)
        pc = np.clip(p, self.origin, top)
        out_vec = p - pc
        out_d = np.linalg.norm(out_vec, axis=1)
        u = (pc - self.origin) / self.cell_m
        i0 = np.minimum(u.astype(np.int64), n - 2)  # u >= 0 after the clip: truncation is the floor
        fx, fy, fz = (u - i0).T
        nyz, nz = n[1] * n[2], n[2]
        base = i0[:, 0] * nyz + i0[:, 1] * nz + i0[:, 2]
        offs = np.array([0, 1, nz, nz + 1, nyz, nyz + 1, nyz + nz, nyz + nz + 1])
        c = self.values.ravel().take(base[:, None] + offs)  # corners (x, y, z) in binary order zyx
        c000, c001, c010, c011, c100, c101, c110, c111 = c.T
        gx_, gy_, gz_ = 1 - fx, 1 - fy, 1 - fz
        c00 = c000 * gx_ + c100 * fx
        c01 = c001 * gx_ + c101 * fx
        c10 = c010 * gx_ + c110 * fx
        c11 = c011 * gx_ + c111 * fx
        c0 = c00 * gy_ + c10 * fy
        c1 = c01 * gy_ + c11 * fy
        d = c0 * gz_ + c1 * fz
        gx = ((c100 - c000) * gy_ * gz_ + (c110 - c010) * fy * gz_ + (c101 - c001) * gy_ * fz + (c111 - c011) * fy * fz)
        gy = (c10 - c00) * gz_ + (c11 - c01) * fz
        gz = c1 - c0
        g = np.stack([gx, gy, gz], axis=1) / self.cell_m
        outside = out_d > 0
        if outside.any():
            g[outside] = out_vec[outside] / out_d[outside, None] + g[outside] * (out_vec[outside] == 0)
            d = d + out_d
        return d.reshape(shape), g.reshape(*shape, 3)


def _planes(hull: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """A hull's distinct face planes (unit normals, offsets): coplanar triangles give one plane."""
    n = np.asarray(hull.face_normals)
    o = np.einsum("fi,fi->f", n, np.asarray(hull.triangles)[:, 0])
    _, keep = np.unique(np.round(np.column_stack([n, o]), 6), axis=0, return_index=True)
    return n[np.sort(keep)], o[np.sort(keep)]


# ---- the terms (each returns its value (B,) and its gradients) ---------------------------------


def contact_distance(d: np.ndarray, delta_m: float = CONTACT_DELTA_M) -> tuple[np.ndarray, np.ndarray]:
    """E_contact of contacts with signed distances d (B, G): mean_g sqrt(d^2 + delta^2) - delta,
    and dE/dd (B, G)."""
    root = np.sqrt(d ** 2 + delta_m ** 2)
    G = d.shape[1]
    return (root - delta_m).mean(axis=1), d / root / G


def force_closure(c: np.ndarray, m: np.ndarray, centre: np.ndarray, size_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E_fc = |sum_g m_g|^2 + |sum_g ((c_g - o) / L) x m_g|^2 of contacts c (B, G, 3) with unit
    pushing directions m (B, G, 3); returns E (B,), dE/dc, dE/dm (B, G, 3)."""
    F = m.sum(axis=1)
    r = (c - centre) / size_m
    tau = np.cross(r, m).sum(axis=1)
    E = (F ** 2).sum(axis=1) + (tau ** 2).sum(axis=1)
    dc = 2.0 / size_m * np.cross(m, tau[:, None])
    dm = 2.0 * F[:, None] + 2.0 * np.cross(tau[:, None], r)
    return E, dc, dm


def affordance_loss(c: np.ndarray, m: np.ndarray, tree: cKDTree, region_p: np.ndarray, region_n: np.ndarray,
                    gamma: float = GAMMA) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """L_dist (B,), L_dir (B,) of contacts c (B, G, 3) with hand normals m (B, G, 3) on the region,
    and dL_dist/dc, dL_dir/dm (B, G, 3) (the nearest region point is held fixed: piecewise exact).
    L_aff = W_DIST L_dist + W_DIR L_dir."""
    B, G = c.shape[:2]
    dist, nn = tree.query(c.reshape(-1, 3))
    dist, nn = dist.reshape(B, G), nn.reshape(B, G)
    rp, rn = region_p[nn], region_n[nn]
    align = -np.einsum("bgi,bgi->bg", m, rn)
    hinge = np.maximum(0.0, 1.0 - gamma - align)
    d_dist = (c - rp) / np.maximum(dist, 1e-12)[..., None] / G
    d_dir = (hinge > 0)[..., None] * rn / G
    return dist.mean(axis=1), hinge.mean(axis=1), d_dist, d_dir, nn


def penetration_depth(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """E_pen = sum_p max(0, -d_p) of signed distances d (B, N); returns E (B,) and dE/dd (B, N)."""
    return np.maximum(0.0, -d).sum(axis=1), -1.0 * (d < 0)


def table_penetration(x: np.ndarray, radii: np.ndarray, table_z: float) -> tuple[np.ndarray, np.ndarray]:
    """E_table = sum_s max(0, r_s - (x_s,z - z_table)) of spheres at x (B, S, 3); E (B,), dE/dx."""
    depth = radii - (x[..., 2] - table_z)
    g = np.zeros_like(x)
    g[..., 2] = -1.0 * (depth > 0)
    return np.maximum(0.0, depth).sum(axis=1), g


def self_penetration(x: np.ndarray, radii: np.ndarray, pairs: np.ndarray,
                     incidence: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """E_self = sum over pairs (a, b) of max(0, r_a + r_b - |x_a - x_b|); E (B,), dE/dx (B, S, 3)."""
    if incidence is None:
        incidence = _incidence(pairs, len(radii))
    a, b = pairs[:, 0], pairs[:, 1]
    diff = x[:, a] - x[:, b]
    nd = np.linalg.norm(diff, axis=2)
    over = radii[a] + radii[b] - nd
    u = -1.0 * (over > 0)[..., None] * diff / np.maximum(nd, 1e-12)[..., None]
    g = np.matmul(u.transpose(0, 2, 1), incidence).transpose(0, 2, 1)
    return np.maximum(0.0, over).sum(axis=1), g


def limit_violation(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """E_limit = sum_k max(0, q_k - hi_k) + max(0, lo_k - q_k) of commands q (B, 6); E (B,), dE/dq."""
    return (np.maximum(0.0, q - hi) + np.maximum(0.0, lo - q)).sum(axis=1), (q > hi) * 1.0 - (q < lo) * 1.0


def _incidence(pairs: np.ndarray, count: int) -> np.ndarray:
    """(P, S): +1 at a pair's first sphere, -1 at its second (scatters pair gradients onto spheres)."""
    inc = np.zeros((len(pairs), count))
    inc[np.arange(len(pairs)), pairs[:, 0]] = 1.0
    inc[np.arange(len(pairs)), pairs[:, 1]] = -1.0
    return inc


# ---- the energy -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class EnergyWeights:
    """Weights of the total energy E = sum of weight x term (`affordance` multiplies L_aff)."""

    contact: float = 10.0
    force_closure: float = 0.1
    penetration: float = 100.0
    table: float = 100.0
    self: float = 10.0
    limit: float = 10.0
    affordance: float = 20.0


@dataclass(frozen=True, eq=False)
class Evaluation:
    """One batched evaluation: total (B,), terms {name: (B,)}, gradient (B, 12) d total / d(v, w, q6),
    the contacts c (B, G, 3) with normals m (B, G, 3) and their sdf (B, G)."""

    total: np.ndarray
    terms: dict[str, np.ndarray]
    gradient: np.ndarray | None
    contacts: np.ndarray
    contact_normals: np.ndarray
    contact_sdf: np.ndarray


class GraspEnergy:
    """The optimizer's energy on one object and region (object frame), for batches of candidates:
    E = w_contact E_contact + w_fc E_fc + w_pen E_pen + w_table E_table + w_self E_self + w_limit E_limit
    + w_aff (W_DIST L_dist + W_DIR L_dir), the last only with `use_affordance`."""

    def __init__(self, hand: BatchedHand, obj: GraspObject, region_points_obj: np.ndarray, region_normals_obj: np.ndarray,
                 weights: EnergyWeights = EnergyWeights(), use_affordance: bool = True,
                 table_z_obj: float | None = None, sdf: ObjectSDF | None = None) -> None:
        self.hand = hand
        self.sdf = sdf or ObjectSDF.build(obj)
        self.region_p = np.asarray(region_points_obj, dtype=np.float64)
        n = np.asarray(region_normals_obj, dtype=np.float64)
        self.region_n = n / np.linalg.norm(n, axis=1, keepdims=True)
        self.tree = cKDTree(self.region_p)
        self.weights = weights
        self.use_affordance = use_affordance
        self.table_z = table_z_obj
        v = np.concatenate([h.vertices for h in obj.hulls_obj])
        self.centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        self.size = obj.size_m
        self.pairs = hand.self_pairs()
        self.incidence = _incidence(self.pairs, len(hand.proxy.radii_m))

    def __call__(self, T_obj_palm: np.ndarray, q6: np.ndarray, gradient: bool = True) -> Evaluation:
        h, w = self.hand, self.weights
        T = np.asarray(T_obj_palm, dtype=np.float64)
        q = np.asarray(q6, dtype=np.float64)
        B = len(T)
        xpos, xmat, axis, anchor = h.forward(T, q)
        terms: dict[str, np.ndarray] = {}
        items = []
        # contacts: per group, the candidate with the smallest sdf
        cp = h.points(xpos, xmat, h.contact)
        d_all, g_all = self.sdf(cp.p)
        sel = np.zeros((B, len(GROUPS)), dtype=int)
        for k in range(len(GROUPS)):
            idx = np.flatnonzero(h.contact_group == k)
            sel[:, k] = idx[np.argmin(d_all[:, idx], axis=1)]
        rows = np.arange(B)[:, None]
        c, m = cp.p[rows, sel], cp.m[rows, sel]
        dc, gc = d_all[rows, sel], g_all[rows, sel]
        terms["contact"], dd = contact_distance(dc)
        dE_dc = w.contact * dd[..., None] * gc
        terms["force_closure"], fc_c, fc_m = force_closure(c, m, self.centre, self.size)
        dE_dc += w.force_closure * fc_c
        dE_dm = w.force_closure * fc_m
        terms["aff_dist"], terms["aff_dir"], a_c, a_m, _ = affordance_loss(c, m, self.tree, self.region_p, self.region_n)
        if self.use_affordance:
            dE_dc += w.affordance * W_DIST * a_c
            dE_dm += w.affordance * W_DIR * a_m
        items.append((h.contact.body_ids[sel], c, dE_dc, m, dE_dm))
        # penetration of the surface samples
        sp = h.points(xpos, xmat, h.surface)
        ds, gs = self.sdf(sp.p)
        terms["penetration"], dpen = penetration_depth(ds)
        items.append((h.surface.body_ids, sp.p, w.penetration * dpen[..., None] * gs, None, None))
        # table and self-penetration of the sphere proxy
        pr = h.proxy
        xs = h.sphere_centres(xpos, xmat, pr)
        if self.table_z is not None:
            terms["table"], g_tab = table_penetration(xs, pr.radii_m, self.table_z)
        else:
            terms["table"], g_tab = np.zeros(B), np.zeros_like(xs)
        terms["self"], g_self = self_penetration(xs, pr.radii_m, self.pairs, self.incidence)
        items.append((pr.body_ids, xs, w.table * g_tab + w.self * g_self, None, None))
        terms["limit"], g_lim = limit_violation(q, h.lo, h.hi)
        total = (w.contact * terms["contact"] + w.force_closure * terms["force_closure"] + w.penetration * terms["penetration"]
                 + w.table * terms["table"] + w.self * terms["self"] + w.limit * terms["limit"])
        if self.use_affordance:
            total = total + w.affordance * (W_DIST * terms["aff_dist"] + W_DIR * terms["aff_dir"])
        grad = None
        if gradient:
            grad = h.backward(T, axis, anchor, items)
            grad[:, 6:] += w.limit * g_lim
        return Evaluation(total, terms, grad, c, m, dc)
