"""The Inspire RH56 as a floating hand for grasp synthesis: palm frame, coupling, points, Jacobians.

`HandModel.load()` compiles the robot description's hand (`zerodex.robot.hand_description`) with a
free joint at its root, so that a grasp is a palm pose plus a 6-DoF command. It offers the 6 -> 12
coupled joint map, the command limits, contact candidate points on the inner surfaces of the
phalanges and the palm (with normals), the fingertip points, a sphere proxy of every link for
penetration terms, and Jacobians of any link point with respect to the palm's twist and the 6 DoF
(MuJoCo's `mj_jac` chained through the linkage).

Palm frame (`T_world_palm`, the robot description's ``palm`` site): origin at the centre of the
palm surface; +z out of the palm (the approach axis: a grasp moves the palm along +z onto the
object); +x towards the fingertips; +y across the palm towards the little finger (the lateral
axis). The thumb sits on the index side (-y), in front of the palm (+z).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np
import trimesh

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import compose, invert, quat_wxyz_to_matrix, rigid_transform
from zerodex.geometry.surface_sampling import farthest_point_indices
from zerodex.grasp.errors import GraspError
from zerodex.robot import HAND_DOF_NAMES, HAND_JOINTS, driver_ranges_rad, hand_description
from zerodex.robot.mjcf import HAND_ROOT_BODY

HAND_JOINT_NAMES: tuple[str, ...] = tuple(j.robosuite_joint for j in HAND_JOINTS)
"""The 12 joints, in the order of every (12,) joint vector of this package (robosuite's names)."""
FINGER_NAMES: tuple[str, ...] = ("little", "ring", "middle", "index", "thumb")
"""The five fingers, in the order of `HandModel.fingertips_world`."""
LINK_FINGER: dict[str, str] = {"r_palm": "palm", "r_thumb": "thumb", "r_index": "index", "r_middle": "middle",
                               "r_ring": "ring", "r_pinky": "little"}
"""Body-name prefix -> the finger (or palm) a link belongs to; the longest matching prefix wins."""
FINGER_DOF: dict[str, str] = {"little": "little", "ring": "ring", "middle": "middle", "index": "index",
                              "thumb": "thumb_bend"}
"""The DoF that closes each finger."""
FINGERTIP_SITES: tuple[str, ...] = ("tip_little", "tip_ring", "tip_middle", "tip_index", "tip_thumb")
PALM_SITE = "palm"
ROOT_BODY = HAND_ROOT_BODY

COUPLING_GAIN = np.zeros((12, 6))
"""(12, 6): d q_12 / d q_6 of the linkage (constant)."""
COUPLING_OFFSET_RAD = np.zeros(12)
"""(12,): q_12 = COUPLING_OFFSET_RAD + COUPLING_GAIN @ q_6."""
for _i, _joint in enumerate(HAND_JOINTS):
    COUPLING_GAIN[_i, HAND_DOF_NAMES.index(_joint.dof)] = _joint.gain
    COUPLING_OFFSET_RAD[_i] = _joint.offset_rad

#: Inner-surface selection: a finger point is inner when its outward normal is within this
#: angle's cosine of the direction the point moves as its finger closes.
INNER_COS = 0.5
#: A palm point is inner when its normal is within this cosine of the palm's +z and it lies within
#: PALM_FACE_DEPTH_M of the palm surface.
PALM_INNER_COS = 0.8
PALM_FACE_DEPTH_M = 0.006
#: Reference command (normalized 0..1 per DoF) at which the inner surfaces are selected.
REFERENCE_COMMAND_01 = np.array([0.4, 0.4, 0.4, 0.4, 0.4, 0.8])
#: Contact candidates kept per link (farthest-point subsampled), and for the palm.
POINTS_PER_PHALANX = 12
POINTS_ON_PALM = 24
#: Spheres per link in the collision proxy, and for the palm.
SPHERES_PER_PHALANX = 3
SPHERES_ON_PALM = 12
#: Vertices of a link's mesh the proxy's k-means runs on (a random subset; radii use all vertices).
PROXY_FIT_VERTICES = 3000


def joint_angles_12(q6_rad: np.ndarray) -> np.ndarray:
    """(12,) joint angles in `HAND_JOINT_NAMES` order for a (6,) command (RH56 order), by the linkage."""
    q6 = _command(q6_rad)
    return COUPLING_OFFSET_RAD + COUPLING_GAIN @ q6


def command_limits_rad() -> np.ndarray:
    """(6, 2): lower and upper limits of the 6-DoF command (rad), RH56 order."""
    return driver_ranges_rad()


def clip_command(q6_rad: np.ndarray) -> np.ndarray:
    """The (6,) command clipped into `command_limits_rad`."""
    lim = command_limits_rad()
    return np.clip(_command(q6_rad), lim[:, 0], lim[:, 1])


def command_from_normalized(q6_01: np.ndarray) -> np.ndarray:
    """(6,) rad from (6,) normalized values (0 open, 1 closed; thumb rotation 1 = fully opposed)."""
    v = np.asarray(q6_01, dtype=np.float64)
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise GraspError(f"hand command: expected 6 finite normalized values, got {v.tolist()}")
    lim = command_limits_rad()
    return lim[:, 0] + np.clip(v, 0.0, 1.0) * (lim[:, 1] - lim[:, 0])


@dataclass(frozen=True, eq=False)
class LinkPoints:
    """Points fixed on the hand's links, with outward normals.

    body_ids  (N,) int, MuJoCo body of each point in `HandModel.model`
    finger    (N,) str, "palm", "thumb", "index", "middle", "ring" or "little"
    p_body    (N, 3) float64, metres, in the body's frame
    n_body    (N, 3) float64, unit outward normals in the body's frame
    """

    body_ids: np.ndarray
    finger: tuple[str, ...]
    p_body: np.ndarray
    n_body: np.ndarray

    def __len__(self) -> int:
        return len(self.body_ids)


@dataclass(frozen=True, eq=False)
class SphereProxy:
    """Spheres covering every link's collision mesh (each mesh vertex lies in one of its link's spheres).

    body_ids (S,), centers_body (S, 3) metres in the body's frame, radii_m (S,).
    """

    body_ids: np.ndarray
    finger: tuple[str, ...]
    centers_body: np.ndarray
    radii_m: np.ndarray


class HandModel:
    """The floating RH56 hand: MuJoCo kinematics on a hand-only model (free joint at the root).

    Not thread-safe (one `MjData`); `HandModel.load()` returns a shared instance per process.
    """

    def __init__(self, seed: int = 0) -> None:
        spec = hand_description()
        spec.body(ROOT_BODY).add_freejoint(name="root")
        self.model: mujoco.MjModel = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._joint_qpos = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
                                     for n in HAND_JOINT_NAMES])
        self._joint_dof = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
                                    for n in HAND_JOINT_NAMES])
        self._palm_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, PALM_SITE)
        self._tip_sites = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in FINGERTIP_SITES])
        self.root_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ROOT_BODY)
        self.collision_geoms = np.array([g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]])
        self._quat = np.zeros(4)
        self.body_finger = {b: _finger_of(m.body(b).name) for b in range(1, m.nbody)}
        # The palm site in the root body's frame, at the zero pose.
        self._set(np.eye(4), np.zeros(6), root=True)
        T_world_root = _pose(self.data.xpos[self.root_body], self.data.xmat[self.root_body])
        T_world_palm = _pose(self.data.site_xpos[self._palm_site], self.data.site_xmat[self._palm_site])
        self.T_root_palm = compose(invert(T_world_root), T_world_palm)
        self._T_palm_root = invert(self.T_root_palm)
        tips = []
        for s in self._tip_sites:
            tips.append((int(m.site_bodyid[s]), m.site_pos[s].copy()))
        self.fingertips = LinkPoints(np.array([b for b, _ in tips]), FINGER_NAMES,
                                     np.array([p for _, p in tips]), np.zeros((5, 3)))
        rng = np.random.default_rng(seed)
        self.link_meshes = {int(m.geom_bodyid[g]): self._geom_mesh_body(g) for g in self.collision_geoms}
        self.contact_points = self._inner_points(rng)
        self.proxy = self._sphere_proxy(rng)

    @staticmethod
    @lru_cache(maxsize=1)
    def load() -> "HandModel":
        """The process's shared hand model (compiling the meshes takes about a second)."""
        return HandModel()

    # ---- kinematics ---------------------------------------------------------------------------

    def set_pose(self, T_world_palm: np.ndarray, q6_rad: np.ndarray) -> mujoco.MjData:
        """Put the hand at `T_world_palm` with command `q6_rad`, run `mj_kinematics`; return the data."""
        self._set(_palm_pose(T_world_palm), _command(q6_rad))
        return self.data

    def root_pose(self, T_world_palm: np.ndarray) -> np.ndarray:
        """4x4 `T_world_root`: the hand root body's pose (what the free joint holds) for a palm pose."""
        return _palm_pose(T_world_palm) @ self._T_palm_root

    def points_world(self, T_world_palm: np.ndarray, q6_rad: np.ndarray, points: LinkPoints) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) positions and (N, 3) normals of `points` in the world frame."""
        d = self.set_pose(T_world_palm, q6_rad)
        return self._points_now(d, points)

    def fingertips_world(self, T_world_palm: np.ndarray, q6_rad: np.ndarray) -> np.ndarray:
        """(5, 3) fingertip centres in the world frame, order `FINGER_NAMES`."""
        d = self.set_pose(T_world_palm, q6_rad)
        return d.site_xpos[self._tip_sites].copy()

    def proxy_world(self, T_world_palm: np.ndarray, q6_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, 3) centres in the world frame and (S,) radii (m) of the collision proxy's spheres."""
        d = self.set_pose(T_world_palm, q6_rad)
        R = d.xmat[self.proxy.body_ids].reshape(-1, 3, 3)
        return d.xpos[self.proxy.body_ids] + np.einsum("sij,sj->si", R, self.proxy.centers_body), self.proxy.radii_m.copy()

    def point_jacobian(self, T_world_palm: np.ndarray, q6_rad: np.ndarray, points: LinkPoints) -> np.ndarray:
        """(N, 3, 12): d p_world / d (v_palm, w_palm, q6) for each point.

        Columns 0-2: the palm's translation in the world frame; 3-5: its rotation about world axes
        through the palm origin (a small rotation `w` moves a point by `w x (p - p_palm)`);
        6-11: the 6-DoF command (RH56 order), through the linkage.
        """
        d = self.set_pose(T_world_palm, q6_rad)
        mujoco.mj_comPos(self.model, d)  # mj_jac reads the DoF axes it computes
        p_world, _ = self._points_now(d, points)
        p_palm = np.asarray(T_world_palm, dtype=np.float64)[:3, 3]
        J = np.zeros((len(points), 3, 12))
        jacp = np.zeros((3, self.model.nv))
        for i, (b, p) in enumerate(zip(points.body_ids, p_world)):
            J[i, :, :3] = np.eye(3)
            J[i, :, 3:6] = -_skew(p - p_palm)
            mujoco.mj_jac(self.model, d, jacp, None, p, int(b))
            J[i, :, 6:] = jacp[:, self._joint_dof] @ COUPLING_GAIN
        return J

    # ---- construction helpers -----------------------------------------------------------------

    def _set(self, T_world_palm: np.ndarray, q6: np.ndarray, root: bool = False) -> None:
        d = self.data
        T_world_root = T_world_palm if root else T_world_palm @ self._T_palm_root
        d.qpos[0:3] = T_world_root[:3, 3]
        # MuJoCo's conversion here: this is the inner loop of closing and validation, and the
        # pose was checked by _palm_pose already.
        mujoco.mju_mat2Quat(self._quat, T_world_root[:3, :3].flatten())
        d.qpos[3:7] = self._quat
        d.qpos[self._joint_qpos] = joint_angles_12(q6)
        mujoco.mj_kinematics(self.model, d)

    @staticmethod
    def _points_now(d: mujoco.MjData, points: LinkPoints) -> tuple[np.ndarray, np.ndarray]:
        R = d.xmat[points.body_ids].reshape(-1, 3, 3)
        p = d.xpos[points.body_ids] + np.einsum("nij,nj->ni", R, points.p_body)
        n = np.einsum("nij,nj->ni", R, points.n_body)
        return p, n

    def _geom_mesh_body(self, g: int) -> trimesh.Trimesh:
        m = self.model
        mid = int(m.geom_dataid[g])
        v = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        f = m.mesh_face[m.mesh_faceadr[mid]: m.mesh_faceadr[mid] + m.mesh_facenum[mid]]
        R = quat_wxyz_to_matrix(m.geom_quat[g])
        return trimesh.Trimesh(v @ R.T + m.geom_pos[g], f, process=False)

    def _inner_points(self, rng: np.random.Generator) -> LinkPoints:
        q_ref = command_from_normalized(REFERENCE_COMMAND_01)
        T = np.eye(4)
        bodies, fingers, ps, ns = [], [], [], []
        for b, mesh in self.link_meshes.items():
            finger = self.body_finger[b]
            p, fi = trimesh.sample.sample_surface(mesh, 600, seed=int(rng.integers(2**31)))
            n = mesh.face_normals[fi]
            probe = LinkPoints(np.full(len(p), b), (finger,) * len(p), p, n)
            pw, nw = self.points_world(T, q_ref, probe)
            if finger == "palm":
                # T is the palm frame: world coordinates are palm coordinates here
                keep = (nw[:, 2] > PALM_INNER_COS) & (pw[:, 2] > -PALM_FACE_DEPTH_M)
                count = POINTS_ON_PALM
            else:
                J = self.point_jacobian(T, q_ref, probe)[:, :, 6 + HAND_DOF_NAMES.index(FINGER_DOF[finger])]
                if np.max(np.linalg.norm(J, axis=1)) < 1e-6:
                    continue  # the thumb's yaw link: closing the thumb does not move it
                v = J / np.maximum(np.linalg.norm(J, axis=1, keepdims=True), 1e-12)
                keep = np.einsum("ni,ni->n", v, nw) > INNER_COS
                count = POINTS_PER_PHALANX
            if keep.sum() < count:
                raise GraspError(f"hand model: link {self.model.body(b).name!r} has only {int(keep.sum())} "
                                 f"inner surface samples")
            idx = farthest_point_indices(p[keep], count, rng)
            bodies += [b] * count
            fingers += [finger] * count
            ps.append(p[keep][idx])
            ns.append(n[keep][idx])
        return LinkPoints(np.array(bodies), tuple(fingers), np.concatenate(ps), np.concatenate(ns))

    def _sphere_proxy(self, rng: np.random.Generator) -> SphereProxy:
        bodies, fingers, cs, rs = [], [], [], []
        for b, mesh in self.link_meshes.items():
            finger = self.body_finger[b]
            k = SPHERES_ON_PALM if finger == "palm" else SPHERES_PER_PHALANX
            pts = np.asarray(mesh.vertices)
            # Lloyd iterations on a subsample (the meshes have up to tens of thousands of vertices);
            # the final assignment and the radii use every vertex, so every vertex stays covered
            sub = pts[rng.choice(len(pts), PROXY_FIT_VERTICES, replace=False)] if len(pts) > PROXY_FIT_VERTICES else pts
            centres = sub[farthest_point_indices(sub, k, rng)]
            for _ in range(20):
                label = np.argmin(_sq_dist(sub, centres), axis=1)
                centres = np.array([sub[label == j].mean(axis=0) if np.any(label == j) else centres[j] for j in range(k)])
            label = np.argmin(_sq_dist(pts, centres), axis=1)
            for j in range(k):
                if not np.any(label == j):
                    continue
                bodies.append(b)
                fingers.append(finger)
                cs.append(centres[j])
                rs.append(float(np.max(np.linalg.norm(pts[label == j] - centres[j], axis=1))))
        return SphereProxy(np.array(bodies), tuple(fingers), np.array(cs), np.array(rs))


def _finger_of(body_name: str) -> str:
    best = ""
    for prefix in LINK_FINGER:
        if body_name.startswith(prefix) and len(prefix) > len(best):
            best = prefix
    return LINK_FINGER.get(best, "root")


def _command(q6_rad: np.ndarray) -> np.ndarray:
    q6 = np.asarray(q6_rad, dtype=np.float64)
    if q6.shape != (6,) or not np.all(np.isfinite(q6)):
        raise GraspError(f"hand command: expected shape (6,) finite in order {HAND_DOF_NAMES}, got {q6.tolist()}")
    return q6


def _palm_pose(T: np.ndarray) -> np.ndarray:
    """A cheap check of a 4x4 rigid transform (shape, finite, orthonormal rotation, last row)."""
    try:
        return rigid_transform(T, "T_world_palm")
    except GeometryError as exc:
        raise GraspError(str(exc)) from None


def _pose(xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(xmat).reshape(3, 3)
    T[:3, 3] = xpos
    return T


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) squared distances."""
    return (a * a).sum(axis=1)[:, None] - 2.0 * a @ b.T + (b * b).sum(axis=1)[None]


