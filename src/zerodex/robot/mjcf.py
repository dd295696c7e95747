"""The MJCF assembly of the xArm7 with the Inspire right hand at its flange, from robosuite's assets.

The description holds what the robot is: links, meshes, inertias (the hand's made the real
hand's), joint ranges, the hand's linkage as joint equality constraints, the flange-to-hand
mount and the flange, palm and fingertip sites. It holds no actuators, gains or gravity
compensation: how the robot is driven belongs to whoever drives it (the simulator adds its
servos in `zerodex.sim.robot`; a planner may use the description as it is).

`arm_description` and `hand_description` give the two parts, `mount_hand` joins them;
`build_robot_description` does all three.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from zerodex.geometry.se3 import matrix_to_quat_wxyz
from zerodex.robot.arm import ARM_JOINT_LIMITS_RAD, ARM_JOINT_NAMES, BASE_BODY
from zerodex.robot.assets import robot_assets
from zerodex.robot.errors import RobotError
from zerodex.robot.hand import (
    HAND_FINGER_LINK_MASS_KG,
    HAND_JOINTS,
    HAND_PALM_MASS_KG,
    HAND_THUMB_LINK_MASS_KG,
)
from zerodex.robot.mounting import (
    FINGERTIP_POINTS,
    FLANGE_SITE,
    HAND_PREFIX,
    P_PALMMESH_PALM_M,
    R_FLANGE_PALMMESH,
    R_PALMMESH_PALM,
)

#: The body of robosuite's hand that the palm frame and the palm mass belong to.
PALM_BODY = "r_palm"
#: The root body of robosuite's hand (attached to the flange).
HAND_ROOT_BODY = "right_hand"
#: Name of the equality constraint of a coupled joint (before prefixes), from its linkage role.
COUPLING_PREFIX = "couple_"
#: The flange disc: robosuite's link7, which carries the hand.
FLANGE_BODY = "link7"


def build_robot_description() -> mujoco.MjSpec:
    """The arm with the coupled hand mounted on its flange, as one spec (root body ``base``)."""
    return mount_hand(arm_description(), hand_description())


def arm_description() -> mujoco.MjSpec:
    """robosuite's xArm7 without its motors, cameras and end-effector marker body.

    Joint ranges come from `ARM_JOINT_LIMITS_RAD`; link7's flange mesh is restored and the
    flange site added; contacts between the welded base and link1 are excluded.
    """
    arm = _load_spec(robot_assets().arm_xml)
    if arm.compiler.degree:
        raise RobotError("robot assets: robosuite's arm XML is expected to use radians")
    for actuator in list(arm.actuators):
        arm.delete(actuator)
    for camera in list(arm.cameras):
        arm.delete(camera)
    arm.delete(arm.body("right_hand"))
    for name, limits in zip(ARM_JOINT_NAMES, ARM_JOINT_LIMITS_RAD):
        joint = arm.joint(name)
        if joint is None:
            raise RobotError(f"robot assets: the arm has no joint {name!r}")
        joint.range = np.array(limits)
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    arm.add_exclude(name="base_link1", bodyname1=BASE_BODY, bodyname2="link1")
    link7 = arm.body(FLANGE_BODY)
    # robosuite's xarm7 leaves link7 (the 28 mm flange disc) without a geom; restore it.
    if not any(g.type == mujoco.mjtGeom.mjGEOM_MESH for g in link7.geoms):
        link7.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="link7", material="white", group=1)
    link7.add_site(name=FLANGE_SITE, pos=[0.0, 0.0, 0.0], size=[0.005, 0, 0], group=4)
    return arm


def hand_description() -> mujoco.MjSpec:
    """robosuite's Inspire right hand with the real hand's linkage, ranges and masses, no actuators.

    Every joint gets the range of `HAND_JOINTS`; each coupled joint follows its driver through a
    joint equality constraint named ``couple_<linkage role>`` (MuJoCo's default solver
    parameters: a driver sets them to its needs); the palm and fingertip sites are added.
    """
    hand = _load_spec(robot_assets().hand_xml)
    if hand.compiler.degree:
        raise RobotError("robot assets: robosuite's hand XML is expected to use radians")
    for joint in HAND_JOINTS:
        js = hand.joint(joint.robosuite_joint)
        if js is None:
            raise RobotError(f"inspire hand spec: joint {joint.robosuite_joint!r} not found")
        js.range = np.array(joint.range_rad)
        js.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    for actuator in list(hand.actuators):
        hand.delete(actuator)
    for joint in HAND_JOINTS:
        if joint.is_driver:
            continue
        eq = hand.add_equality(
            name=COUPLING_PREFIX + joint.linkage_role,
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=joint.robosuite_joint,
            name2=joint.driver_joint,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
        )
        eq.data[:5] = [joint.offset_rad, joint.gain, 0.0, 0.0, 0.0]
    set_real_hand_masses(hand)
    for geom in hand.geoms:  # collision meshes duplicate the visual ones: hide them (group 3)
        if geom.contype != 0 or geom.conaffinity != 0:
            geom.group = 3
    hand.delete(hand.body("eef"))
    hand.body(PALM_BODY).add_site(
        name="palm", pos=P_PALMMESH_PALM_M, quat=matrix_to_quat_wxyz(R_PALMMESH_PALM), size=[0.005, 0, 0], group=4,
    )
    for site_name, (body_name, pos) in FINGERTIP_POINTS.items():
        hand.body(body_name).add_site(name=site_name, pos=list(pos), size=[0.004, 0, 0], group=4)
    hand.body(HAND_ROOT_BODY).quat = np.array([1.0, 0.0, 0.0, 0.0])
    return hand


def mount_hand(arm: mujoco.MjSpec, hand: mujoco.MjSpec) -> mujoco.MjSpec:
    """Attach `hand`'s root at the flange (names prefixed ``hand/``); returns `arm`, which holds both."""
    hand.option.integrator = arm.option.integrator
    mount = arm.body(FLANGE_BODY).add_frame(pos=[0.0, 0.0, 0.0], quat=matrix_to_quat_wxyz(R_FLANGE_PALMMESH))
    mount.attach_body(hand.body(HAND_ROOT_BODY), HAND_PREFIX, "")
    return arm


def set_real_hand_masses(hand: mujoco.MjSpec) -> None:
    """Give the hand's links the real hand's masses: visual meshes weigh nothing, each link's
    collision mesh carries the link's mass."""
    for geom in hand.geoms:
        visual_only = geom.contype == 0 and geom.conaffinity == 0
        if visual_only:
            geom.mass = 0.0
            geom.density = 0.0
            continue
        body = geom.parent.name
        if body == PALM_BODY:
            geom.mass = HAND_PALM_MASS_KG
        elif body.startswith("r_thumb"):
            geom.mass = HAND_THUMB_LINK_MASS_KG
        else:
            geom.mass = HAND_FINGER_LINK_MASS_KG


def _load_spec(path: Path) -> mujoco.MjSpec:
    """Load an XML as a spec, making mesh paths absolute so it can be attached anywhere."""
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser's message
        raise RobotError(f"robot assets: cannot parse {path}: {exc}") from exc
    mesh_dir = (path.parent / (spec.meshdir or "")).resolve()
    for mesh in spec.meshes:
        mesh.file = str((mesh_dir / mesh.file).resolve())
    spec.meshdir = ""
    return spec
