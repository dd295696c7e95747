"""The simulated drive of the Inspire RH56 hand: one position servo per DoF, stiff couplings.

The hand's kinematics (its 6 DoF, the linkage table `HAND_JOINTS`, ranges, masses) are the
robot description's (`zerodex.robot.hand`, `zerodex.robot.mjcf`); this module adds what MuJoCo
needs to drive it like the real one: a position actuator on each of the 6 driving joints, the
joints' damping and rotor inertia, and stiff solver parameters for the coupling constraints.

Why equality constraints rather than a 6 -> 12 command mapping: with a mapping, each joint is a
separate servo, so a distal segment blocked by an object lets the proximal one keep closing; a
constraint makes each finger one degree of freedom, as the linkage does, so contact on any
segment stops the whole finger, and the coupled joints obey the ratio even under load.
"""

from __future__ import annotations

import mujoco
import numpy as np

from zerodex.robot.hand import HAND_DOF_NAMES, HAND_JOINTS, driver_joint
from zerodex.robot.hand_drive import (  # noqa: F401  (re-exported: the drive's numbers live in the robot description)
    COUPLING_SOLREF,
    HAND_GAINS,
    HAND_JOINT_ARMATURE,
    HAND_JOINT_DAMPING,
    HandActuatorGains,
)
from zerodex.robot.mjcf import COUPLING_PREFIX
from zerodex.sim.errors import SimError


def add_hand_servos(hand: mujoco.MjSpec, actuator_prefix: str = "") -> None:
    """Drive a hand description (`zerodex.robot.mjcf.hand_description`) like the real hand.

    Sets every hand joint's damping and armature, adds one position actuator per DoF (named
    ``actuator_prefix + dof``) and stiffens the coupling constraints. Raises SimError when the
    spec lacks a joint of the table or a coupling constraint.
    """
    for joint in HAND_JOINTS:
        js = hand.joint(joint.robosuite_joint)
        if js is None:
            raise SimError(f"inspire hand spec: joint {joint.robosuite_joint!r} not found")
        js.damping = np.array([HAND_JOINT_DAMPING, 0.0, 0.0])
        js.armature = HAND_JOINT_ARMATURE
    for dof in HAND_DOF_NAMES:
        drv = driver_joint(dof)
        gains = HAND_GAINS[dof]
        act = hand.add_actuator(name=actuator_prefix + dof, target=drv.robosuite_joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=gains.kp)
        act.ctrlrange = np.array(drv.range_rad)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = np.array([-gains.force_limit_nm, gains.force_limit_nm])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    couplings = {eq.name: eq for eq in hand.equalities}
    for joint in HAND_JOINTS:
        if joint.is_driver:
            continue
        eq = couplings.get(COUPLING_PREFIX + joint.linkage_role)
        if eq is None:
            raise SimError(f"inspire hand spec: coupling constraint {COUPLING_PREFIX + joint.linkage_role!r} not found")
        eq.solref = np.array(COUPLING_SOLREF)
