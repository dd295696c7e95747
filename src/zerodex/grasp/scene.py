"""The MuJoCo scene where grasps are closed and validated: the RH56 on a mocap mount and one free object.

The object's frame is the world frame (its free joint starts at the identity), so a palm pose in the
object frame, `T_obj_palm`, is also the hand's pose in the world. The hand's collision meshes are
replaced by their convex hulls (what MuJoCo collides anyway), so that a scene compiles in
milliseconds once `HandModel` has compiled the full meshes; the visual meshes are kept only for
rendering (`visual=True`).

The hand is driven by position servos on its 6 DoF (`HandDrive`) whose defaults are the robot
description's drive (`zerodex.robot.hand_drive`), the numbers the simulator uses too; the grasp layer
may not import the simulator (`zerodex.sim`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import mujoco
import numpy as np
import trimesh

from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import FINGER_NAMES, HandModel, joint_angles_12
from zerodex.grasp.support import SupportPlane
from zerodex.robot import DISTAL_BODY_SUFFIX, HAND_DOF_NAMES, HAND_JOINTS, driver_joint, hand_description
from zerodex.robot.hand_drive import COUPLING_SOLREF, HAND_GAINS, HAND_JOINT_ARMATURE, HAND_JOINT_DAMPING
from zerodex.robot.mjcf import COUPLING_PREFIX, HAND_ROOT_BODY

OBJECT_BODY = "object"
GRAVITY_M_S2 = 9.81
HULL_VERTICES = 96
"""Vertices kept of each hand link's convex hull (robosuite's hulls have 700-1200; collision time
grows with them): a farthest-point subset, whose hull lies inside the link's (`coarse_hull`)."""
HAND_CONTYPE, HAND_CONAFFINITY = 2, 1
OBJECT_CONTYPE, OBJECT_CONAFFINITY = 1, 2
"""Collision bits: the hand collides with the object, not with itself (neither pair's bits match)."""
DEFAULT_DENSITY_KG_M3 = 500.0
"""Density assumed for an object whose mass is unknown (kg/m^3): between wood and water, close to
a filled plastic container's average."""


@dataclass(frozen=True)
class PhysicsSettings:
    """Contact and solver settings of the grasp scene (the validation protocol's physics).

    friction: tangential, torsional, rolling coefficients on every hand and object geom (condim 6
    keeps all three; MuJoCo takes the larger of two geoms' values).
    """

    timestep_s: float = 0.005
    friction: tuple[float, float, float] = (0.6, 0.02, 0.0001)
    condim: int = 6
    impratio: float = 10.0
    noslip_iterations: int = 0
    solver_iterations: int = 100
    ls_iterations: int = 50

    def __post_init__(self) -> None:
        if not (0.0 < self.timestep_s <= 0.01):
            raise GraspError(f"physics settings: timestep_s must lie in (0, 0.01], got {self.timestep_s}")
        if self.condim not in (1, 3, 4, 6):
            raise GraspError(f"physics settings: condim must be 1, 3, 4 or 6, got {self.condim}")
        if self.solver_iterations < 1 or self.ls_iterations < 1:
            raise GraspError(f"physics settings: solver and line-search iterations must be at least 1, got "
                             f"{self.solver_iterations}, {self.ls_iterations}")
        if min(self.friction) < 0 or self.impratio < 1:
            raise GraspError(f"physics settings: friction {self.friction} and impratio {self.impratio} out of range")


@dataclass(frozen=True)
class HandDrive:
    """Position servos of the 6 DoF: stiffness kp (N m/rad) and torque limit (N m) per DoF, RH56 order.

    Defaults: the robot description's drive (`zerodex.robot.hand_drive`, the same numbers the
    simulator uses): a finger presses with at most 1 N m (about 10 N at the fingertip, the RH56's
    stated fingertip force), the thumb bend with 1.5 N m.
    """

    kp: tuple[float, ...] = tuple(HAND_GAINS[d].kp for d in HAND_DOF_NAMES)
    force_limit_nm: tuple[float, ...] = tuple(HAND_GAINS[d].force_limit_nm for d in HAND_DOF_NAMES)
    damping: float = HAND_JOINT_DAMPING
    armature: float = HAND_JOINT_ARMATURE
    coupling_solref: tuple[float, float] = COUPLING_SOLREF


@dataclass(frozen=True, eq=False)
class GraspObject:
    """An object to grasp, in its own frame: convex pieces (MuJoCo collides each piece's convex hull).

    density_kg_m3 turns the pieces' volume into a mass (the pipeline knows no masses).
    """

    name: str
    pieces_obj: tuple[trimesh.Trimesh, ...]
    density_kg_m3: float = DEFAULT_DENSITY_KG_M3
    _hulls: tuple[trimesh.Trimesh, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.name:
            raise GraspError("grasp object: name must not be empty")
        if not self.pieces_obj:
            raise GraspError(f"grasp object {self.name!r}: no pieces")
        if not (self.density_kg_m3 > 0 and np.isfinite(self.density_kg_m3)):
            raise GraspError(f"grasp object {self.name!r}: density must be positive, got {self.density_kg_m3}")
        hulls = []
        for i, piece in enumerate(self.pieces_obj):
            v = np.asarray(piece.vertices, dtype=np.float64)
            if len(v) < 4 or not np.all(np.isfinite(v)):
                raise GraspError(f"grasp object {self.name!r}: piece {i} has {len(v)} vertices or non-finite ones")
            try:
                hull = trimesh.convex.convex_hull(v)
            except Exception as exc:  # qhull refuses coplanar points
                raise GraspError(f"grasp object {self.name!r}: piece {i} is flat (no hull: {exc})") from None
            if hull.volume <= 1e-9:
                raise GraspError(f"grasp object {self.name!r}: piece {i} is flat (hull volume {hull.volume:.2e} m^3)")
            hulls.append(hull)
        object.__setattr__(self, "pieces_obj", tuple(self.pieces_obj))
        object.__setattr__(self, "_hulls", tuple(hulls))

    def __getstate__(self) -> dict:
        # The pieces and hulls as arrays only: a trimesh keeps what it computed in a cache, and an
        # r-tree there (built by a nearest-point query) does not survive pickling into a worker
        # process (rtree's handle is a C pointer: its destructor fails there, "Index_Destroy").
        def arrays(meshes):
            return [(np.asarray(m.vertices), np.asarray(m.faces)) for m in meshes]

        return {"name": self.name, "density_kg_m3": self.density_kg_m3, "pieces": arrays(self.pieces_obj),
                "hulls": arrays(self._hulls)}

    def __setstate__(self, state: dict) -> None:
        def meshes(arrays):
            return tuple(trimesh.Trimesh(vertices=v, faces=f, process=False) for v, f in arrays)

        object.__setattr__(self, "name", state["name"])
        object.__setattr__(self, "density_kg_m3", state["density_kg_m3"])
        object.__setattr__(self, "pieces_obj", meshes(state["pieces"]))
        object.__setattr__(self, "_hulls", meshes(state["hulls"]))

    @classmethod
    def from_mesh(cls, name: str, mesh_obj: trimesh.Trimesh, density_kg_m3: float = DEFAULT_DENSITY_KG_M3) -> "GraspObject":
        """One piece: the mesh's convex hull (right for convex objects such as cans and boxes)."""
        return cls(name, (mesh_obj,), density_kg_m3)

    @property
    def hulls_obj(self) -> tuple[trimesh.Trimesh, ...]:
        return self._hulls

    @property
    def volume_m3(self) -> float:
        return float(sum(h.volume for h in self._hulls))

    @property
    def mass_kg(self) -> float:
        return self.volume_m3 * self.density_kg_m3

    @property
    def size_m(self) -> float:
        """Half the largest extent of the object's bounding box (metres): the lever of the test torque."""
        v = np.concatenate([h.vertices for h in self._hulls])
        return float(0.5 * np.max(v.max(axis=0) - v.min(axis=0)))

    def surface_points(self, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(count, 3) area-weighted samples on the pieces' hull surfaces and (count, 3) outward normals."""
        mesh = trimesh.util.concatenate(list(self._hulls))
        p, fi = trimesh.sample.sample_surface(mesh, count, seed=seed)
        return np.asarray(p), np.asarray(mesh.face_normals[fi])


class GraspScene:
    """One object (free, frame = world at the start) and the hand on a mocap mount, gravity off."""

    def __init__(self, obj: GraspObject, hand: HandModel | None = None, physics: PhysicsSettings = PhysicsSettings(),
                 drive: HandDrive = HandDrive(), visual: bool = False) -> None:
        self.object = obj
        self.hand = hand or HandModel.load()
        self.physics = physics
        spec = _hand_spec(self.hand, physics, drive, visual)
        body = spec.worldbody.add_body(name=OBJECT_BODY)
        body.add_freejoint(name="object_root")
        for i, hull in enumerate(obj.hulls_obj):
            spec.add_mesh(name=f"object_piece_{i:03d}", uservert=np.asarray(hull.vertices).flatten().tolist())
            body.add_geom(name=f"object_piece_{i:03d}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"object_piece_{i:03d}",
                          density=obj.density_kg_m3, contype=OBJECT_CONTYPE, conaffinity=OBJECT_CONAFFINITY, condim=physics.condim, friction=list(physics.friction),
                          rgba=[0.85, 0.55, 0.2, 1.0])
        self.model: mujoco.MjModel = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.object_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        self.object_geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] == self.object_body])
        self._object_qpos = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object_root")])
        self._mocap = int(m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HAND_ROOT_BODY)])
        self._joint_qpos = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.robosuite_joint)]
                                     for j in HAND_JOINTS])
        self._actuators = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, dof) for dof in HAND_DOF_NAMES])
        finger_of_body = {m.body(b).name: f for b, f in ((b, self.hand.body_finger.get(b)) for b in range(self.hand.model.nbody))}
        hand_geoms = [g for g in range(m.ngeom) if (m.geom_contype[g] or m.geom_conaffinity[g]) and m.geom_bodyid[g] != self.object_body]
        self.finger_geoms: dict[str, np.ndarray] = {
            f: np.array([g for g in hand_geoms if finger_of_body.get(m.body(int(m.geom_bodyid[g])).name) == f])
            for f in ("palm", *FINGER_NAMES)
        }
        self._fromto = np.zeros(6)
        self._quat = np.zeros(4)
        self._hand_hull_geoms = np.array([g for g in hand_geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH])
        distal = {b for b in range(m.nbody) if m.body(b).name.endswith(DISTAL_BODY_SUFFIX)}
        self._hull_is_tip = np.array([int(m.geom_bodyid[g]) in distal for g in self._hand_hull_geoms], dtype=bool)
        self._hand_hull_vertices = [
            m.mesh_vert[m.mesh_vertadr[m.geom_dataid[g]]:m.mesh_vertadr[m.geom_dataid[g]] + m.mesh_vertnum[m.geom_dataid[g]]].copy()
            for g in self._hand_hull_geoms
        ]

    @property
    def mass_kg(self) -> float:
        """The object's mass as MuJoCo computed it from the hulls' volume and the density."""
        return float(self.model.body_mass[self.object_body])

    def set_grasp(self, T_obj_palm: np.ndarray, q6_rad: np.ndarray) -> None:
        """Reset: object at the identity, at rest; hand at `T_obj_palm` with joints and servo targets
        at `q6_rad`; forward kinematics and contacts computed."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        T_world_root = np.asarray(T_obj_palm, dtype=np.float64) @ self.hand._T_palm_root
        d.mocap_pos[self._mocap] = T_world_root[:3, 3]
        mujoco.mju_mat2Quat(self._quat, T_world_root[:3, :3].flatten())
        d.mocap_quat[self._mocap] = self._quat
        d.qpos[self._object_qpos:self._object_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[self._joint_qpos] = joint_angles_12(q6_rad)
        d.ctrl[self._actuators] = q6_rad
        mujoco.mj_forward(m, d)

    def set_fingers(self, q6_rad: np.ndarray) -> None:
        """Move only the hand's joints (kinematics, no dynamics): the object stays where it is."""
        self.data.qpos[self._joint_qpos] = joint_angles_12(q6_rad)
        mujoco.mj_kinematics(self.model, self.data)

    def set_ctrl(self, q6_rad: np.ndarray) -> None:
        self.data.ctrl[self._actuators] = q6_rad

    def finger_distance(self, finger: str, distmax: float = 0.05) -> float:
        """Smallest signed distance (m) between a finger's (or the palm's) links and the object;
        negative is penetration depth; `distmax` when farther."""
        best = distmax
        for g, o in self._near_pairs(self.finger_geoms[finger], distmax):
            best = min(best, mujoco.mj_geomDistance(self.model, self.data, g, o, distmax, self._fromto))
        return float(best)

    def _near_pairs(self, hand_geoms: np.ndarray, distmax: float) -> list[tuple[int, int]]:
        """(hand geom, object geom) pairs whose bounding spheres come within `distmax` (a broad phase:
        an object of many pieces needs only the few pieces near a finger measured)."""
        xpos = self.data.geom_xpos
        rb = self.model.geom_rbound
        gap = (np.linalg.norm(xpos[hand_geoms][:, None] - xpos[self.object_geoms][None], axis=2)
               - rb[hand_geoms][:, None] - rb[self.object_geoms][None])
        gi, oi = np.nonzero(gap < distmax)
        return [(int(hand_geoms[i]), int(self.object_geoms[j])) for i, j in zip(gi, oi)]

    def hand_points_obj(self) -> np.ndarray:
        """(N, 3) the vertices of every hand collision hull at the current kinematics, in the object
        frame at the reset (the scene's world)."""
        d = self.data
        return np.concatenate([v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
                               for g, v in zip(self._hand_hull_geoms, self._hand_hull_vertices)])

    def lowest_hand_height_m(self, support: SupportPlane) -> float:
        """The least signed height (m) of the hand's collision hulls above `support` now (negative:
        under it)."""
        return float(support.height_m(self.hand_points_obj()).min())

    def lowest_heights_m(self, support: SupportPlane) -> tuple[float, float]:
        """(rest, tips): the least signed height (m) above `support` of the hand's non-distal hulls
        (palm, proximal and middle links) and of its distal phalanges (the fingertips), now."""
        d = self.data
        rest, tips = np.inf, np.inf
        for g, v, tip in zip(self._hand_hull_geoms, self._hand_hull_vertices, self._hull_is_tip):
            h = float(support.height_m(v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]).min())
            if tip:
                tips = min(tips, h)
            else:
                rest = min(rest, h)
        return rest, tips

    def hand_clears(self, support: SupportPlane) -> bool:
        """Whether the hand now keeps to `support`'s rule (`SupportPlane.clears_hand`)."""
        return support.clears_hand(*self.lowest_heights_m(support))

    def approach_penetration_m(self, T_obj_palm: np.ndarray, q6_rad: np.ndarray,
                               backs_m: tuple[float, ...], approach_palm: np.ndarray | None = None,
                               support: SupportPlane | None = None) -> float:
        """Deepest penetration (m, 0 when clear) of the hand at `q6_rad` into the object at the palm
        poses `T_obj_palm` backed off by each of `backs_m` against `approach_palm` (palm frame, unit;
        default the palm's z): the straight approach the motion layer takes from the pregrasp to the
        grasp. With `support`, a hand point below the support's clearance counts as penetration by
        its shortfall too. Leaves the hand at the last back-off."""
        T0 = np.asarray(T_obj_palm, dtype=np.float64)
        d_obj = T0[:3, 2] if approach_palm is None else T0[:3, :3] @ np.asarray(approach_palm, dtype=np.float64)
        worst = 0.0
        for back in backs_m:
            T = T0.copy()
            T[:3, 3] -= back * d_obj
            self.set_grasp(T, q6_rad)
            worst = max(worst, -min(self.distances(distmax=0.005).values()))
            if support is not None:
                worst = max(worst, support.clearance_m - self.lowest_hand_height_m(support))
        return worst

    def distances(self, distmax: float = 0.05) -> dict[str, float]:
        """`finger_distance` for the palm and every finger."""
        return {f: self.finger_distance(f, distmax) for f in ("palm", *FINGER_NAMES)}

    def object_pose(self) -> np.ndarray:
        """4x4 `T_world_obj` now (the identity at the reset)."""
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[self.object_body].reshape(3, 3)
        T[:3, 3] = self.data.xpos[self.object_body]
        return T

    def hand_contacts(self) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
        """Active hand-object contacts: (finger, position (3,), normal into the hand (3,), distance m)."""
        out = []
        m, d = self.model, self.data
        finger_of_geom = {int(g): f for f, gs in self.finger_geoms.items() for g in gs}
        obj = set(int(g) for g in self.object_geoms)
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in obj and g2 in finger_of_geom:
                out.append((finger_of_geom[g2], c.pos.copy(), c.frame[:3].copy(), float(c.dist)))
            elif g2 in obj and g1 in finger_of_geom:
                out.append((finger_of_geom[g1], c.pos.copy(), -c.frame[:3].copy(), float(c.dist)))
        return out


def coarse_hull(mesh: trimesh.Trimesh, count: int) -> trimesh.Trimesh:
    """The convex hull of `count` of the mesh hull's vertices spread by farthest-point sampling
    (deterministic: it starts from the vertex farthest from the centroid)."""
    v = np.asarray(mesh.convex_hull.vertices)
    if len(v) <= count:
        return trimesh.convex.convex_hull(v)
    idx = [int(np.argmax(np.linalg.norm(v - v.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(v - v[idx[0]], axis=1)
    for _ in range(1, count):
        i = int(np.argmax(dist))
        idx.append(i)
        dist = np.minimum(dist, np.linalg.norm(v - v[i], axis=1))
    return trimesh.convex.convex_hull(v[idx])


@lru_cache(maxsize=4)
def _link_hulls(hand: HandModel, count: int) -> dict[str, trimesh.Trimesh]:
    """Each hand link's `coarse_hull`, by body name: computed once per hand model (most of a scene's
    build time otherwise)."""
    return {hand.model.body(b).name: coarse_hull(mesh, count) for b, mesh in hand.link_meshes.items()}


def _hand_spec(hand: HandModel, physics: PhysicsSettings, drive: HandDrive, visual: bool) -> mujoco.MjSpec:
    spec = hand_description()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = physics.timestep_s
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = physics.impratio
    spec.option.noslip_iterations = physics.noslip_iterations
    spec.option.iterations = physics.solver_iterations
    spec.option.ls_iterations = physics.ls_iterations
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    hulls = _link_hulls(hand, HULL_VERTICES)
    used = set()
    for geom in list(spec.geoms):
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        collides = geom.contype != 0 or geom.conaffinity != 0
        if not collides:
            if visual:
                used.add(geom.meshname)
                geom.material = ""
                geom.rgba = [0.75, 0.75, 0.78, 1.0]
            else:
                spec.delete(geom)
            continue
        body = geom.parent.name
        name = f"hull_{body}"
        spec.add_mesh(name=name, uservert=np.asarray(hulls[body].vertices).flatten().tolist())
        geom.meshname = name
        geom.pos = [0.0, 0.0, 0.0]
        geom.quat = [1.0, 0.0, 0.0, 0.0]
        geom.contype, geom.conaffinity = HAND_CONTYPE, HAND_CONAFFINITY
        geom.condim = physics.condim
        geom.friction = list(physics.friction)
        if visual:
            geom.group = 3
    for mesh in list(spec.meshes):
        if not mesh.name.startswith("hull_") and mesh.name not in used:
            spec.delete(mesh)
    if visual:
        spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
        spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
        spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                         rgb1=[0.55, 0.65, 0.8], rgb2=[0.15, 0.15, 0.2], width=64, height=64)
    spec.body(HAND_ROOT_BODY).mocap = True
    for joint in HAND_JOINTS:
        js = spec.joint(joint.robosuite_joint)
        js.damping = np.array([drive.damping, 0.0, 0.0])
        js.armature = drive.armature
    for i, dof in enumerate(HAND_DOF_NAMES):
        drv = driver_joint(dof)
        act = spec.add_actuator(name=dof, target=drv.robosuite_joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=drive.kp[i])
        act.ctrlrange = np.array(drv.range_rad)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = np.array([-drive.force_limit_nm[i], drive.force_limit_nm[i]])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for eq in spec.equalities:
        if eq.name.startswith(COUPLING_PREFIX):
            eq.solref = np.array(drive.coupling_solref)
    return spec
