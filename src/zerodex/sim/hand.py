"""The Inspire RH56 right hand as the real one is driven: 6 actuated DoF, coupled finger joints.

robosuite's ``inspire_right_hand.xml`` gives each of the 12 hand joints its own position
actuator. The real hand has one motor per finger (plus two for the thumb) and a linkage that
couples each finger's joints. This module holds, in one table (`HAND_JOINTS`), how robosuite's
joints map to the real hand's linkage, and edits a hand `mujoco.MjSpec` so that it behaves like
the real one: the 12 robosuite actuators are replaced by 6 position actuators on the driving
joints, and every coupled joint follows its driver through a MuJoCo joint equality constraint
(``q_coupled = offset + gain * q_driver``).

Why equality constraints rather than a 6 -> 12 command mapping: with a mapping, each joint is a
separate servo, so a distal segment blocked by an object lets the proximal one keep closing; a
constraint makes each finger one degree of freedom, as the linkage does, so contact on any
segment stops the whole finger, and the coupled joints obey the ratio even under load.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from zerodex.sim.errors import SimError

HAND_DOF_NAMES: tuple[str, ...] = (
    "little",
    "ring",
    "middle",
    "index",
    "thumb_bend",
    "thumb_rotation",
)
"""The 6 actuated DoF, in the real RH56 hand's command order."""

# The maker's linkage (RH56 URDF mimic joints), in radians.
FINGER_INTERMEDIATE_GAIN = 1.06399
FINGER_INTERMEDIATE_OFFSET_RAD = -0.04545
FINGER_PROXIMAL_RANGE_RAD = (0.0, 1.47)
THUMB_INTERMEDIATE_GAIN = 1.334
THUMB_DISTAL_GAIN = 0.667
THUMB_PITCH_RANGE_RAD = (0.0, 0.6)
THUMB_YAW_RANGE_RAD = (0.0, 1.308)

_COUPLED_RANGE_MARGIN_RAD = 0.02
"""Coupled joints get this much room beyond the linkage's image, so their limits never fight
the coupling constraint."""


@dataclass(frozen=True)
class HandJoint:
    """One of robosuite's 12 hand joints and its role in the real hand's linkage.

    A coupled joint follows ``q = offset_rad + gain * q_driver``; a driver has gain 1, offset 0
    and `driver_joint` equal to its own name. `range_rad` is the range the model uses (the real
    hand's for drivers, the linkage's image plus a small margin for coupled joints), which
    replaces robosuite's.
    """

    robosuite_joint: str
    robosuite_actuator: str
    linkage_role: str
    dof: str
    driver_joint: str
    gain: float
    offset_rad: float
    range_rad: tuple[float, float]

    @property
    def is_driver(self) -> bool:
        return self.driver_joint == self.robosuite_joint

    def follow(self, q_driver_rad: float) -> float:
        """The joint's angle for a driver angle (rad)."""
        return self.offset_rad + self.gain * q_driver_rad


def _finger_joints(finger_rs: str, dof: str) -> tuple[HandJoint, HandJoint]:
    proximal = f"joint_r_{finger_rs}_proximal"
    lo, hi = FINGER_PROXIMAL_RANGE_RAD
    coupled_lo = FINGER_INTERMEDIATE_OFFSET_RAD + FINGER_INTERMEDIATE_GAIN * lo
    coupled_hi = FINGER_INTERMEDIATE_OFFSET_RAD + FINGER_INTERMEDIATE_GAIN * hi
    return (
        HandJoint(proximal, f"{finger_rs}_proximal_drive", f"{dof}_proximal", dof, proximal,
                  1.0, 0.0, FINGER_PROXIMAL_RANGE_RAD),
        HandJoint(f"joint_r_{finger_rs}_distal", f"{finger_rs}_distal_drive",
                  f"{dof}_intermediate", dof, proximal,
                  FINGER_INTERMEDIATE_GAIN, FINGER_INTERMEDIATE_OFFSET_RAD,
                  (coupled_lo - _COUPLED_RANGE_MARGIN_RAD, coupled_hi + _COUPLED_RANGE_MARGIN_RAD)),
    )


_PITCH = "joint_r_thumb_proximal_2"
_YAW = "joint_r_thumb_proximal_1"
_PITCH_HI = THUMB_PITCH_RANGE_RAD[1]

HAND_JOINTS: tuple[HandJoint, ...] = (
    *_finger_joints("pinky", "little"),
    *_finger_joints("ring", "ring"),
    *_finger_joints("middle", "middle"),
    *_finger_joints("index", "index"),
    HandJoint(_PITCH, "thumb_proximal_2_drive", "thumb_proximal_pitch", "thumb_bend", _PITCH,
              1.0, 0.0, THUMB_PITCH_RANGE_RAD),
    HandJoint("joint_r_thumb_middle", "thumb_middle_drive", "thumb_intermediate", "thumb_bend",
              _PITCH, THUMB_INTERMEDIATE_GAIN, 0.0,
              (-_COUPLED_RANGE_MARGIN_RAD, THUMB_INTERMEDIATE_GAIN * _PITCH_HI + _COUPLED_RANGE_MARGIN_RAD)),
    HandJoint("joint_r_thumb_distal", "thumb_distal_drive", "thumb_distal", "thumb_bend",
              _PITCH, THUMB_DISTAL_GAIN, 0.0,
              (-_COUPLED_RANGE_MARGIN_RAD, THUMB_DISTAL_GAIN * _PITCH_HI + _COUPLED_RANGE_MARGIN_RAD)),
    HandJoint(_YAW, "thumb_proximal_1_drive", "thumb_proximal_yaw", "thumb_rotation", _YAW,
              1.0, 0.0, THUMB_YAW_RANGE_RAD),
)
"""robosuite joint -> real linkage. The single place where robosuite's hand names appear."""


@dataclass(frozen=True)
class HandActuatorGains:
    """Position servo of one driving joint: stiffness (N m/rad) and torque limit (N m)."""

    kp: float
    force_limit_nm: float


HAND_JOINT_DAMPING = 0.2
"""Viscous damping of every hand joint (N m s/rad); robosuite's 1.0 made the fingers sluggish."""
HAND_JOINT_ARMATURE = 0.002
"""Reflected rotor inertia of the geared finger motors (kg m^2); keeps the stiff servos stable
at a 2 ms time step."""
HAND_GAINS: dict[str, HandActuatorGains] = {
    "little": HandActuatorGains(kp=5.0, force_limit_nm=1.0),
    "ring": HandActuatorGains(kp=5.0, force_limit_nm=1.0),
    "middle": HandActuatorGains(kp=5.0, force_limit_nm=1.0),
    "index": HandActuatorGains(kp=5.0, force_limit_nm=1.0),
    "thumb_bend": HandActuatorGains(kp=8.0, force_limit_nm=1.5),
    "thumb_rotation": HandActuatorGains(kp=5.0, force_limit_nm=1.0),
}
COUPLING_SOLREF = (0.01, 1.0)
"""Time constant (s) and damping ratio of the coupling constraints: stiffer than MuJoCo's
default 0.02 s so the linkage yields little under load."""


HAND_PALM_MASS_KG = 0.35
HAND_FINGER_LINK_MASS_KG = 0.015
HAND_THUMB_LINK_MASS_KG = 0.02
"""Masses of the hand's links: 0.35 + 8 x 0.015 + 4 x 0.02 = 0.55 kg, the real RH56's weight
(robosuite gives each finger link 0.1 kg plus its visual mesh's volume at water density,
1.8 kg in all)."""


def driver_joint(dof: str) -> HandJoint:
    """The driving joint of one of the 6 DoF (see `HAND_DOF_NAMES`)."""
    for joint in HAND_JOINTS:
        if joint.dof == dof and joint.is_driver:
            return joint
    raise SimError(f"hand: unknown DoF {dof!r}; expected one of {HAND_DOF_NAMES}")


def driver_ranges_rad() -> np.ndarray:
    """(6, 2) float64: lower and upper limits of the 6 driving joints, in DoF order."""
    return np.array([driver_joint(dof).range_rad for dof in HAND_DOF_NAMES], dtype=np.float64)


def normalized_to_rad(command_01: np.ndarray) -> np.ndarray:
    """Map a (6,) command in 0 (open) .. 1 (closed; thumb: fully rotated) to driver angles (rad).

    Values outside 0..1 raise SimError.
    """
    cmd = _as_command(command_01, "normalized hand command")
    if np.any(cmd < 0.0) or np.any(cmd > 1.0):
        raise SimError(f"normalized hand command: values must lie in 0..1, got {cmd.tolist()}")
    ranges = driver_ranges_rad()
    return ranges[:, 0] + cmd * (ranges[:, 1] - ranges[:, 0])


def rad_to_normalized(command_rad: np.ndarray) -> np.ndarray:
    """Inverse of `normalized_to_rad` (no range check: readings may overshoot slightly)."""
    cmd = _as_command(command_rad, "hand command")
    ranges = driver_ranges_rad()
    return (cmd - ranges[:, 0]) / (ranges[:, 1] - ranges[:, 0])


def coupled_joint_angles(command_rad: np.ndarray) -> dict[str, float]:
    """All 12 robosuite joint angles (rad) implied by a (6,) driver command, keyed by joint name."""
    cmd = _as_command(command_rad, "hand command")
    by_driver = {driver_joint(dof).robosuite_joint: float(q) for dof, q in zip(HAND_DOF_NAMES, cmd)}
    return {j.robosuite_joint: j.follow(by_driver[j.driver_joint]) for j in HAND_JOINTS}


def check_command_rad(command_rad: np.ndarray, tolerance_rad: float = 1e-9) -> np.ndarray:
    """Validate a (6,) driver command in radians against the real hand's ranges; return it."""
    cmd = _as_command(command_rad, "hand command")
    ranges = driver_ranges_rad()
    bad = (cmd < ranges[:, 0] - tolerance_rad) | (cmd > ranges[:, 1] + tolerance_rad)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise SimError(
            f"hand command: DoF {HAND_DOF_NAMES[i]!r} = {cmd[i]:.4f} rad is outside "
            f"[{ranges[i, 0]:.4f}, {ranges[i, 1]:.4f}]"
        )
    return cmd


def couple_hand_spec(hand: mujoco.MjSpec, actuator_prefix: str = "") -> None:
    """Edit a spec loaded from robosuite's Inspire right hand into the real hand's drive.

    Sets every hand joint's range, damping and armature, deletes robosuite's 12 actuators, adds
    one position actuator per DoF (named ``actuator_prefix + dof``) and one joint equality
    constraint per coupled joint. Raises SimError when the spec lacks a joint of the table.
    """
    for joint in HAND_JOINTS:
        js = hand.joint(joint.robosuite_joint)
        if js is None:
            raise SimError(f"inspire hand spec: joint {joint.robosuite_joint!r} not found")
        js.range = np.array(joint.range_rad)
        js.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        js.damping = np.array([HAND_JOINT_DAMPING, 0.0, 0.0])
        js.armature = HAND_JOINT_ARMATURE
    for actuator in list(hand.actuators):
        hand.delete(actuator)
    for dof in HAND_DOF_NAMES:
        drv = driver_joint(dof)
        gains = HAND_GAINS[dof]
        act = hand.add_actuator(
            name=actuator_prefix + dof,
            target=drv.robosuite_joint,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        act.set_to_position(kp=gains.kp)
        act.ctrlrange = np.array(drv.range_rad)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = np.array([-gains.force_limit_nm, gains.force_limit_nm])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for joint in HAND_JOINTS:
        if joint.is_driver:
            continue
        eq = hand.add_equality(
            name=f"couple_{joint.linkage_role}",
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=joint.robosuite_joint,
            name2=joint.driver_joint,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
        )
        eq.data[:5] = [joint.offset_rad, joint.gain, 0.0, 0.0, 0.0]
        eq.solref = np.array(COUPLING_SOLREF)


def set_real_hand_masses(hand: mujoco.MjSpec) -> None:
    """Give the hand's links the real hand's masses: visual meshes weigh nothing, each link's
    collision mesh carries the link's mass (robosuite's palm body is ``r_palm``)."""
    for geom in hand.geoms:
        visual_only = geom.contype == 0 and geom.conaffinity == 0
        if visual_only:
            geom.mass = 0.0
            geom.density = 0.0
            continue
        body = geom.parent.name
        if body == "r_palm":
            geom.mass = HAND_PALM_MASS_KG
        elif body.startswith("r_thumb"):
            geom.mass = HAND_THUMB_LINK_MASS_KG
        else:
            geom.mass = HAND_FINGER_LINK_MASS_KG


def _as_command(values: np.ndarray, what: str) -> np.ndarray:
    cmd = np.asarray(values, dtype=np.float64)
    if cmd.shape != (len(HAND_DOF_NAMES),):
        raise SimError(f"{what}: expected shape (6,) in order {HAND_DOF_NAMES}, got {cmd.shape}")
    if not np.all(np.isfinite(cmd)):
        raise SimError(f"{what}: values must be finite, got {cmd.tolist()}")
    return cmd
