"""The simulated xArm7 with the Inspire right hand: servos on the robot description, runtime control.

The robot itself (assembly from robosuite's assets, joint names and limits, home pose, the
hand's linkage, the mount and frames) is described in `zerodex.robot`. `build_robot_spec` adds
what the simulated plant needs: position servos with their gains, rotor inertia, gravity
compensation and the hand's drive (`zerodex.sim.hand`). `add_robot` composes the robot into a
world `mujoco.MjSpec` (the scene builder adds table, objects and cameras to the same spec);
after compiling, `Robot` binds to (model, data) and gives joint and actuator bookkeeping,
commands, the home pose and frame getters.

Arm control: one position servo per joint (``tau = kp (ctrl - q) - kv qdot``) with gravity
compensated on every robot body, as the real controller does. `Robot.set_arm_targets` feeds a
reference velocity forward by commanding ``ctrl = q_ref + (kv / kp) qdot_ref``, which makes the
servo a PD on both the position and the velocity error. Requires an implicit integrator
(``implicitfast``, which `add_robot` selects) and a time step of at most 2 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import matrix_to_quat_wxyz, rigid_transform
from zerodex.robot import hand as hand_mod
from zerodex.robot.arm import ARM_JOINT_NAMES, ARM_TORQUE_LIMIT_NM, BASE_BODY, HOME_QPOS_ARM
from zerodex.robot.errors import RobotError
from zerodex.robot.hand_command import check_command_rad, normalized_to_rad
from zerodex.robot.mjcf import HAND_ROOT_BODY, arm_description, hand_description, mount_hand
from zerodex.robot.mounting import FINGERTIP_SITES, FLANGE_SITE, HAND_PREFIX, PALM_SITE
from zerodex.sim.errors import SimError
from zerodex.sim.hand import add_hand_servos

ARM_KP: tuple[float, ...] = (3000.0, 3000.0, 2000.0, 2000.0, 1000.0, 1000.0, 500.0)
"""Position gains of the arm servos (N m/rad)."""
ARM_KV: tuple[float, ...] = (60.0, 60.0, 40.0, 40.0, 20.0, 20.0, 10.0)
"""Velocity gains of the arm servos (N m s/rad); kv/kp = 0.02 s for every joint."""
ARM_ARMATURE: tuple[float, ...] = (0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01)
"""Reflected rotor inertia of the harmonic drives (kg m^2)."""

@dataclass(frozen=True)
class RobotSpecHandle:
    """What `add_robot` put into a world spec: the name prefix and the base pose."""

    prefix: str
    T_world_base: np.ndarray

    @property
    def base_body(self) -> str:
        return self.prefix + BASE_BODY

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> Robot:
        """The runtime `Robot` of this handle in a compiled model."""
        return Robot(model, data, prefix=self.prefix)


def build_robot_spec() -> mujoco.MjSpec:
    """A standalone spec of the simulated arm with the coupled Inspire hand at its flange (root: ``base``).

    The robot description (`zerodex.robot.mjcf`) gets position servos (gains `ARM_KP`, `ARM_KV`,
    torque limits `ARM_TORQUE_LIMIT_NM`), rotor inertia, the hand's drive and gravity
    compensation on every body. Raises RobotError when robosuite is not installed.
    """
    arm = arm_description()
    hand = hand_description()
    for name, kp, kv, armature, limit in zip(
        ARM_JOINT_NAMES, ARM_KP, ARM_KV, ARM_ARMATURE, ARM_TORQUE_LIMIT_NM
    ):
        joint = arm.joint(name)
        joint.armature = armature
        act = arm.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp, kv=kv)
        act.ctrlrange = np.array(joint.range)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = np.array([-limit, limit])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    add_hand_servos(hand)
    mount_hand(arm, hand)
    for body in arm.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    return arm


def add_robot(
    spec: mujoco.MjSpec, T_world_base: np.ndarray, prefix: str = "robot/"
) -> RobotSpecHandle:
    """Add the robot into a world spec with its base welded at `T_world_base` (4x4, metres).

    Every element's name gets `prefix`. Sets the spec's integrator to ``implicitfast`` when it
    is MuJoCo's default (Euler), which the stiff servos need. Returns the handle to bind after
    compiling.
    """
    T = _check_transform(T_world_base, "T_world_base")
    if not prefix:
        raise SimError("add_robot: prefix must be non-empty (it keeps robot names apart)")
    robot = build_robot_spec()
    if spec.option.integrator == mujoco.mjtIntegrator.mjINT_EULER:
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    robot.option.integrator = spec.option.integrator
    robot.option.timestep = spec.option.timestep
    frame = spec.worldbody.add_frame(pos=T[:3, 3], quat=matrix_to_quat_wxyz(T[:3, :3]))
    frame.attach_body(robot.body(BASE_BODY), prefix, "")
    return RobotSpecHandle(prefix=prefix, T_world_base=T.copy())


def build_robot_only_model(
    T_world_base: np.ndarray | None = None, timestep_s: float = 0.002, prefix: str = "robot/"
) -> tuple[mujoco.MjModel, RobotSpecHandle]:
    """A model of the robot alone (no floor), for tests and tools. Returns (model, handle)."""
    spec = mujoco.MjSpec()
    spec.modelname = "zerodex_robot"
    spec.option.timestep = timestep_s
    handle = add_robot(spec, np.eye(4) if T_world_base is None else T_world_base, prefix)
    return spec.compile(), handle


class Robot:
    """The arm and hand of a compiled model, bound to one (model, data).

    Methods that take ``data`` default to the bound one. Angles in radians; poses are 4x4.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, prefix: str = "robot/"):
        self.model = model
        self.data = data
        self.prefix = prefix
        self.arm_joint_names = tuple(prefix + n for n in ARM_JOINT_NAMES)
        self.arm_joint_ids = np.array([self._id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.arm_joint_names])
        self.arm_qpos_adr = model.jnt_qposadr[self.arm_joint_ids].copy()
        self.arm_dof_adr = model.jnt_dofadr[self.arm_joint_ids].copy()
        self.arm_limits = model.jnt_range[self.arm_joint_ids].copy()
        self.arm_actuator_ids = np.array([self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in self.arm_joint_names])
        kp = model.actuator_gainprm[self.arm_actuator_ids, 0]
        kv = -model.actuator_biasprm[self.arm_actuator_ids, 2]
        self._arm_kv_over_kp = kv / kp
        self.home_qpos_arm = np.array(HOME_QPOS_ARM, dtype=np.float64)

        hp = prefix + HAND_PREFIX
        self.hand_dof_names = hand_mod.HAND_DOF_NAMES
        self.hand_actuator_ids = np.array(
            [self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, hp + dof) for dof in self.hand_dof_names]
        )
        self.hand_joint_names = tuple(hp + j.robosuite_joint for j in hand_mod.HAND_JOINTS)
        self.hand_joint_ids = np.array([self._id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.hand_joint_names])
        self.hand_qpos_adr = model.jnt_qposadr[self.hand_joint_ids].copy()
        drivers = [hand_mod.driver_joint(dof).robosuite_joint for dof in self.hand_dof_names]
        self.hand_driver_qpos_adr = np.array(
            [model.jnt_qposadr[self._id(mujoco.mjtObj.mjOBJ_JOINT, hp + n)] for n in drivers]
        )
        self.hand_limits = hand_mod.driver_ranges_rad()
        self.home_hand_command = self.hand_limits[:, 0].copy()

        self.base_body_id = self._id(mujoco.mjtObj.mjOBJ_BODY, prefix + BASE_BODY)
        self.body_ids = _subtree_bodies(model, self.base_body_id)
        self.geom_ids = np.flatnonzero(np.isin(model.geom_bodyid, self.body_ids))
        self.hand_body_ids = _subtree_bodies(model, self._id(mujoco.mjtObj.mjOBJ_BODY, hp + HAND_ROOT_BODY))
        self.hand_geom_ids = np.flatnonzero(np.isin(model.geom_bodyid, self.hand_body_ids))
        self.flange_site_id = self._id(mujoco.mjtObj.mjOBJ_SITE, prefix + FLANGE_SITE)
        self.palm_site_id = self._id(mujoco.mjtObj.mjOBJ_SITE, prefix + PALM_SITE)
        self.fingertip_site_ids = {
            finger: self._id(mujoco.mjtObj.mjOBJ_SITE, prefix + site) for finger, site in FINGERTIP_SITES.items()
        }

    # --- commands -----------------------------------------------------------------------

    def set_arm_targets(
        self, q_rad: np.ndarray, qdot_rad_s: np.ndarray | None = None, data: mujoco.MjData | None = None
    ) -> None:
        """Command the 7 arm servos to `q_rad` (7,), optionally feeding `qdot_rad_s` (7,) forward.

        Raises SimError for a wrong shape, non-finite values or a target outside joint limits.
        """
        d = self.data if data is None else data
        q = self._check_arm(q_rad, "arm target")
        ctrl = q
        if qdot_rad_s is not None:
            qdot = np.asarray(qdot_rad_s, dtype=np.float64)
            if qdot.shape != (7,) or not np.all(np.isfinite(qdot)):
                raise SimError(f"arm target velocity: expected 7 finite values, got {qdot.tolist()}")
            ctrl = q + self._arm_kv_over_kp * qdot
        d.ctrl[self.arm_actuator_ids] = ctrl

    def set_hand_command(self, command_rad: np.ndarray, data: mujoco.MjData | None = None) -> None:
        """Command the 6 hand DoF (order `hand_dof_names`) with driving-joint angles in radians."""
        d = self.data if data is None else data
        d.ctrl[self.hand_actuator_ids] = _sim_error(check_command_rad, command_rad)

    def set_hand_command_normalized(self, command_01: np.ndarray, data: mujoco.MjData | None = None) -> None:
        """Command the 6 hand DoF in 0 (open) .. 1 (closed; thumb rotation: fully opposed)."""
        self.set_hand_command(_sim_error(normalized_to_rad, command_01), data)

    def reset_home(self, data: mujoco.MjData | None = None) -> None:
        """Put the arm at home and the hand open, at rest, with the servos holding there."""
        self.set_configuration(self.home_qpos_arm, self.home_hand_command, data)

    def set_configuration(
        self, q_arm_rad: np.ndarray, hand_command_rad: np.ndarray, data: mujoco.MjData | None = None
    ) -> None:
        """Teleport arm and hand (coupled joints consistent) at rest, servos holding, then mj_forward."""
        d = self.data if data is None else data
        q = self._check_arm(q_arm_rad, "arm configuration")
        cmd = _sim_error(check_command_rad, hand_command_rad)
        d.qpos[self.arm_qpos_adr] = q
        d.qvel[self.arm_dof_adr] = 0.0
        angles = hand_mod.coupled_joint_angles(cmd)
        for joint, adr, jid in zip(hand_mod.HAND_JOINTS, self.hand_qpos_adr, self.hand_joint_ids):
            d.qpos[adr] = angles[joint.robosuite_joint]
            d.qvel[self.model.jnt_dofadr[jid]] = 0.0
        self.set_arm_targets(q, data=d)
        self.set_hand_command(cmd, data=d)
        mujoco.mj_forward(self.model, d)

    # --- readings -----------------------------------------------------------------------

    def arm_qpos(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """(7,) arm joint angles (rad)."""
        d = self.data if data is None else data
        return d.qpos[self.arm_qpos_adr].copy()

    def hand_qpos(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """(6,) driving-joint angles of the hand (rad), order `hand_dof_names`."""
        d = self.data if data is None else data
        return d.qpos[self.hand_driver_qpos_adr].copy()

    def hand_joint_qpos(self, data: mujoco.MjData | None = None) -> dict[str, float]:
        """All 12 hand joint angles (rad), keyed by robosuite joint name (without prefixes)."""
        d = self.data if data is None else data
        return {j.robosuite_joint: float(d.qpos[a]) for j, a in zip(hand_mod.HAND_JOINTS, self.hand_qpos_adr)}

    def T_world_flange(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """Pose of the arm's flange (z out of the arm, along the hand's fingers)."""
        return self._site_pose(self.flange_site_id, data)

    def T_world_palm(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """Pose of the palm: origin at the palm's centre, x to the fingertips, z out of the palm,
        y towards the little finger."""
        return self._site_pose(self.palm_site_id, data)

    def T_world_base(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """Pose of the arm's base."""
        d = self.data if data is None else data
        T = np.eye(4)
        T[:3, :3] = d.xmat[self.base_body_id].reshape(3, 3)
        T[:3, 3] = d.xpos[self.base_body_id]
        return T

    def fingertip_positions_world(self, data: mujoco.MjData | None = None) -> dict[str, np.ndarray]:
        """(3,) world position of each fingertip: little, ring, middle, index, thumb."""
        d = self.data if data is None else data
        return {finger: d.site_xpos[sid].copy() for finger, sid in self.fingertip_site_ids.items()}

    def robot_contacts(
        self, data: mujoco.MjData | None = None, max_penetration_m: float = 0.0
    ) -> list[tuple[str, str, float]]:
        """Active contacts that involve a robot geom, deeper than `max_penetration_m`.

        Returns (geom1 name or id, geom2 name or id, signed distance in metres) per contact.
        """
        d = self.data if data is None else data
        robot_geoms = set(self.geom_ids.tolist())
        out = []
        for i in range(d.ncon):
            con = d.contact[i]
            if con.exclude != 0 or con.dist >= -max_penetration_m:
                continue
            if int(con.geom1) in robot_geoms or int(con.geom2) in robot_geoms:
                out.append((self._geom_label(con.geom1), self._geom_label(con.geom2), float(con.dist)))
        return out

    def self_clearance(
        self, data: mujoco.MjData | None = None, distmax_m: float = 0.1
    ) -> tuple[float, str, str]:
        """Smallest distance (m, negative when penetrating) between two robot collision geoms
        that MuJoCo would let collide (other bodies, not parent and child, not excluded), and
        the two geoms; `distmax_m` and two empty names when no pair is closer than that."""
        d = self.data if data is None else data
        m = self.model
        excluded = set(m.exclude_signature.tolist())
        geoms = [int(g) for g in self.geom_ids if m.geom_contype[g] or m.geom_conaffinity[g]]
        best = (float(distmax_m), "", "")
        for i, a in enumerate(geoms):
            for b in geoms[i + 1:]:
                wa, wb = m.body_weldid[m.geom_bodyid[a]], m.body_weldid[m.geom_bodyid[b]]
                if wa == wb or m.body_weldid[m.body_parentid[wa]] == wb or m.body_weldid[m.body_parentid[wb]] == wa:
                    continue
                b1, b2 = sorted((int(m.geom_bodyid[a]), int(m.geom_bodyid[b])))
                if (b1 << 16) + b2 in excluded:
                    continue
                dist = mujoco.mj_geomDistance(m, d, a, b, distmax_m, None)
                if dist < best[0]:
                    best = (float(dist), self._geom_label(a), self._geom_label(b))
        return best

    # --- helpers ------------------------------------------------------------------------

    def _check_arm(self, q_rad: np.ndarray, what: str) -> np.ndarray:
        q = np.asarray(q_rad, dtype=np.float64)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise SimError(f"{what}: expected 7 finite joint angles (rad), got {np.asarray(q_rad).tolist()}")
        lo, hi = self.arm_limits[:, 0], self.arm_limits[:, 1]
        bad = (q < lo) | (q > hi)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise SimError(
                f"{what}: {self.arm_joint_names[i]} = {q[i]:.4f} rad is outside [{lo[i]:.4f}, {hi[i]:.4f}]"
            )
        return q

    def _site_pose(self, site_id: int, data: mujoco.MjData | None) -> np.ndarray:
        d = self.data if data is None else data
        T = np.eye(4)
        T[:3, :3] = d.site_xmat[site_id].reshape(3, 3)
        T[:3, 3] = d.site_xpos[site_id]
        return T

    def _geom_label(self, geom_id: int) -> str:
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, int(geom_id))
        if name:
            return name
        body = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, int(self.model.geom_bodyid[geom_id]))
        return f"geom {int(geom_id)} of body {body}"

    def _id(self, obj: mujoco.mjtObj, name: str) -> int:
        i = mujoco.mj_name2id(self.model, obj, name)
        if i < 0:
            raise SimError(f"robot model: no {obj.name.removeprefix('mjOBJ_').lower()} named {name!r} "
                           f"(was the robot added with prefix {self.prefix!r}?)")
        return int(i)


def _subtree_bodies(model: mujoco.MjModel, root_id: int) -> np.ndarray:
    ids = []
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root_id:
            a = int(model.body_parentid[a])
        if a == root_id:
            ids.append(b)
    return np.array(ids, dtype=np.int64)


def _sim_error(check, value):
    """`check(value)`, with the robot description's RobotError raised as the simulator's SimError."""
    try:
        return check(value)
    except RobotError as exc:
        raise SimError(str(exc)) from None


def _check_transform(T: np.ndarray, what: str) -> np.ndarray:
    try:
        return rigid_transform(T, what)
    except GeometryError as exc:
        raise SimError(str(exc)) from None
