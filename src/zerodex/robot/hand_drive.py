"""The RH56 hand's drive parameters: one position servo per DoF, joint damping, rotor inertia, coupling stiffness.

These are the numbers every MuJoCo model of the hand uses (the simulator's `zerodex.sim.hand` and the
grasp scene `zerodex.grasp.scene`), kept here once so that a grasp validated in the grasp scene is
squeezed with the same servos the simulated robot has.

The torque limit of 1 N m on a finger's proximal joint is about 10 N at the fingertip (a lever of
roughly 0.1 m from the proximal joint to the tip, flexed): the RH56's stated fingertip force. The
thumb bend gets 1.5 N m (its shorter lever, the same order of force at its tip).
"""

from __future__ import annotations

from dataclasses import dataclass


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
"""Servo of each DoF, keyed by `zerodex.robot.hand.HAND_DOF_NAMES`."""
COUPLING_SOLREF = (0.01, 1.0)
"""Time constant (s) and damping ratio of the coupling constraints: stiffer than MuJoCo's
default 0.02 s so the linkage yields little under load."""
