"""The Inspire RH56 right hand's kinematics: 6 actuated DoF and the linkage that couples its joints.

robosuite's ``inspire_right_hand.xml`` models 12 independent joints. The real hand has one motor
per finger (plus two for the thumb) and a linkage that couples each finger's joints. `HAND_JOINTS`
is the one table saying how robosuite's joints map onto that linkage: every coupled joint
follows its driver as ``q_coupled = offset + gain * q_driver``. The model builder (`mjcf.py`)
turns the table into joint ranges and joint equality constraints; a simulator or a planner reads
the same table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.robot.errors import RobotError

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

COUPLED_RANGE_MARGIN_RAD = 0.02
"""Coupled joints get this much room beyond the linkage's image, so their limits never fight
the coupling constraint."""

HAND_PALM_MASS_KG = 0.35
HAND_FINGER_LINK_MASS_KG = 0.015
HAND_THUMB_LINK_MASS_KG = 0.02
"""Masses of the hand's links: 0.35 + 8 x 0.015 + 4 x 0.02 = 0.55 kg, the real RH56's weight
(robosuite gives each finger link 0.1 kg plus its visual mesh's volume at water density,
1.8 kg in all)."""
DISTAL_BODY_SUFFIX = "_distal"
"""The hand's bodies whose name ends so are its distal phalanges, the fingertips
(`r_index_distal`, ..., `r_thumb_distal`)."""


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
                  (coupled_lo - COUPLED_RANGE_MARGIN_RAD, coupled_hi + COUPLED_RANGE_MARGIN_RAD)),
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
              (-COUPLED_RANGE_MARGIN_RAD, THUMB_INTERMEDIATE_GAIN * _PITCH_HI + COUPLED_RANGE_MARGIN_RAD)),
    HandJoint("joint_r_thumb_distal", "thumb_distal_drive", "thumb_distal", "thumb_bend",
              _PITCH, THUMB_DISTAL_GAIN, 0.0,
              (-COUPLED_RANGE_MARGIN_RAD, THUMB_DISTAL_GAIN * _PITCH_HI + COUPLED_RANGE_MARGIN_RAD)),
    HandJoint(_YAW, "thumb_proximal_1_drive", "thumb_proximal_yaw", "thumb_rotation", _YAW,
              1.0, 0.0, THUMB_YAW_RANGE_RAD),
)
"""robosuite joint -> real linkage. The single place where robosuite's hand names appear."""


def driver_joint(dof: str) -> HandJoint:
    """The driving joint of one of the 6 DoF (see `HAND_DOF_NAMES`)."""
    for joint in HAND_JOINTS:
        if joint.dof == dof and joint.is_driver:
            return joint
    raise RobotError(f"hand: unknown DoF {dof!r}; expected one of {HAND_DOF_NAMES}")


def driver_ranges_rad() -> np.ndarray:
    """(6, 2) float64: lower and upper limits of the 6 driving joints, in DoF order."""
    return np.array([driver_joint(dof).range_rad for dof in HAND_DOF_NAMES], dtype=np.float64)


def coupled_joint_angles(command_rad: np.ndarray) -> dict[str, float]:
    """All 12 robosuite joint angles (rad) implied by a (6,) driver command, keyed by joint name."""
    cmd = as_hand_command(command_rad, "hand command")
    by_driver = {driver_joint(dof).robosuite_joint: float(q) for dof, q in zip(HAND_DOF_NAMES, cmd)}
    return {j.robosuite_joint: j.follow(by_driver[j.driver_joint]) for j in HAND_JOINTS}


def as_hand_command(values: np.ndarray, what: str) -> np.ndarray:
    """(6,) float64 from `values`, order `HAND_DOF_NAMES`; RobotError naming `what` for a wrong
    shape or non-finite values."""
    cmd = np.asarray(values, dtype=np.float64)
    if cmd.shape != (len(HAND_DOF_NAMES),):
        raise RobotError(f"{what}: expected shape (6,) in order {HAND_DOF_NAMES}, got {cmd.shape}")
    if not np.all(np.isfinite(cmd)):
        raise RobotError(f"{what}: values must be finite, got {cmd.tolist()}")
    return cmd
