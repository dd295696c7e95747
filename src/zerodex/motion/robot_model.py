"""The model motion planning checks against: the xArm7 + Inspire hand, the table and known objects.

`build_planning_model(obstacles, T_world_base)` compiles one MuJoCo model from the robot
description (`zerodex.robot`) and the obstacles the pipeline knows (the table as a box, every
`KnownObject` as its mesh's convex hull), never from a simulator scene. `PlanningModel` answers
forward kinematics and collision queries for an arm configuration under a `CollisionMode` (the
hand's closure, the object carried in the palm, the object being grasped, which is not checked).

Collision rules (what counts as a hit):
    robot vs obstacle        closer than `clearance_m` (the clearance margin); closer than
                             `support_clearance_m` for a support (the table), whose pose is
                             calibrated rather than estimated, and which a grasp of an object
                             resting on it must come near
    robot vs robot           penetrating, except adjacent links (MuJoCo's parent filter), pairs
                             already touching at the home pose, and pairs inside the hand
                             (closing the fingers is the grasp's business)
    fingertips vs support    under a mode with `tip_contact` (near a grasp of an object lying on
                             the table: the approach's last centimetre, the close, the lift),
                             the hand's distal phalanges may touch the named supports, sinking at
                             most `tip_contact_depth_m` (2 mm) into them; every other link keeps
                             `support_clearance_m`
    carried object vs robot  penetrating, except against the hand and the flange (link7), which
                             hold it
    carried object vs scene  penetrating deeper than `attached_tolerance_m` against what it rests
                             on where it is picked up or put down (`carried_rests_on`), touching
                             anything else; asked as geom distances, since MuJoCo never collides
                             a mocap body with a static one
Meshes collide as their convex hulls (MuJoCo's rule): an object of a few connected pieces (up to
`MAX_COLLISION_PIECES`: a dustpan, a broom, a stove) as the hulls of its pieces, one of many pieces
(a bowl, a bin, a pot) as the hulls of that many groups of neighbouring pieces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterator, Sequence, Union

import mujoco
import numpy as np
import trimesh

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import rigid_transform
from zerodex.geometry.surface_sampling import farthest_point_indices
from zerodex.known_objects import KnownObject, connected_pieces
from zerodex.motion.errors import MotionError
from zerodex.motion.plan import LIMIT_TOLERANCE_RAD
from zerodex.robot import (
    ARM_JOINT_NAMES,
    BASE_BODY,
    DISTAL_BODY_SUFFIX,
    HAND_JOINTS,
    HAND_PREFIX,
    HOME_QPOS_ARM,
    PALM_SITE,
    build_robot_description,
    coupled_joint_angles,
    driver_ranges_rad,
)

XARM7_VELOCITY_LIMIT_RAD_S: tuple[float, ...] = (math.pi,) * 7
"""xArm7 maximum joint speed, 180 deg/s on every joint (UFactory xArm7 data sheet; xarm_ros's
MoveIt joint_limits.yaml uses 3.14 rad/s)."""
XARM7_ACCELERATION_LIMIT_RAD_S2: tuple[float, ...] = (10.0,) * 7
"""Planning joint acceleration limit of the free segments (transit, approach, carry; toppra uses 90 %
of it): half of the SDK's cap below. The data sheet gives no joint acceleration."""
XARM7_SKILL_ACCELERATION_LIMIT_RAD_S2: tuple[float, ...] = (20.0,) * 7
"""Joint acceleration limit of a binding skill segment (a toss, a strike): the cap UFactory's SDK
puts on joint acceleration commands (xarm-python-sdk 1.18.4, the locked version:
`xarm/x3/base.py`, `_min_joint_acc, _max_joint_acc = 0.01, 20.0  # rad/s^2`). A skill's timing is
the skill, so it may use what the arm accepts; free segments keep the margin."""

SUPPORT_NAMES: tuple[str, ...] = ("table",)
"""Obstacles that are supports by default: the table, whose top is known from calibration."""
SUPPORT_CLEARANCE_M = 0.005
"""Clearance (m) of the robot from a support: half the general one, since a grasp of an object
resting on the table brings the fingers near its top, and the table's pose is calibrated, not
estimated (the known objects carry a pose estimator's error, 3 mm and 2 degrees in simulation)."""
CARRIED_CLEARANCE_M = 0.005
"""Clearance (m) of a carried object from the obstacles it does not rest on: a margin, so that a
contact thinner than the dense re-check's step cannot slip between two checks (a carried mug was
once found 3 mm into a neighbour between checks 0.005 rad apart)."""
TIP_CONTACT_DEPTH_M = 0.002
"""How deep (m) a fingertip (distal phalanx) may sink into a support under a mode with `tip_contact`:
a fingertip resting on the table top beside a low object, with the grasp generator's 1.5 mm
(`grasp.support.DEFAULT_TIP_DEPTH_M`) and half a millimetre of play."""
ROBOT_PREFIX = "robot/"
FIRST_LINK_BODY = "link1"
FLANGE_BODY = "link7"
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 1
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 2, 1
"""Robot geoms collide with each other and with obstacles; obstacles never with each other."""


@dataclass(frozen=True)
class ArmLimits:
    """Per-joint limits of the 7 arm joints, (7,) float64 each: position (rad), speed, acceleration
    of the free (re-timed) segments, and the acceleration a binding skill segment may use
    (`skill_acceleration_rad_s2`; None: the same as the free segments')."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_s: np.ndarray
    acceleration_rad_s2: np.ndarray
    skill_acceleration_rad_s2: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.skill_acceleration_rad_s2 is None:
            object.__setattr__(self, "skill_acceleration_rad_s2", self.acceleration_rad_s2)
        for name in ("lower_rad", "upper_rad", "velocity_rad_s", "acceleration_rad_s2", "skill_acceleration_rad_s2"):
            value = np.array(getattr(self, name), dtype=np.float64)
            if value.shape != (7,) or not np.all(np.isfinite(value)):
                raise MotionError(f"arm limits: {name} must be 7 finite values, got {value.tolist()}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if np.any(self.lower_rad >= self.upper_rad):
            raise MotionError("arm limits: every lower position limit must lie under the upper one")
        if np.any(self.velocity_rad_s <= 0) or np.any(self.acceleration_rad_s2 <= 0):
            raise MotionError("arm limits: velocity and acceleration limits must be positive")
        if np.any(self.skill_acceleration_rad_s2 < self.acceleration_rad_s2):
            raise MotionError("arm limits: a skill's acceleration limit cannot lie under the free segments'")

    def first_violation(self, q_arm_rad: np.ndarray, tolerance_rad: float = LIMIT_TOLERANCE_RAD) -> int | None:
        """Index of the first joint outside its position range, or None."""
        for j, (v, lo, hi) in enumerate(zip(np.asarray(q_arm_rad).tolist(), self.lower_rad.tolist(), self.upper_rad.tolist())):
            if v < lo - tolerance_rad or v > hi + tolerance_rad:
                return j
        return None


@dataclass(frozen=True, eq=False)
class BoxObstacle:
    """A box in the scene: its centre pose `T_world_box` (4x4) and half extents (3,), metres."""

    name: str
    T_world_box: np.ndarray
    half_extents_m: np.ndarray

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise MotionError(f"box obstacle: name must be non-empty without '/', got {self.name!r}")
        object.__setattr__(self, "T_world_box", _check_transform(self.T_world_box, f"box '{self.name}'"))
        half = np.asarray(self.half_extents_m, dtype=np.float64)
        if half.shape != (3,) or not np.all(np.isfinite(half)) or np.any(half <= 0):
            raise MotionError(f"box '{self.name}': half extents must be 3 positive values, got {half.tolist()}")
        object.__setattr__(self, "half_extents_m", half)


Obstacle = Union[BoxObstacle, KnownObject]
"""What the planner avoids: boxes (the table) and known objects (meshes at their poses)."""


def table_box(
    top_z_m: float,
    half_size_xy_m: tuple[float, float],
    thickness_m: float,
    center_xy_m: tuple[float, float] = (0.0, 0.0),
    name: str = "table",
) -> BoxObstacle:
    """The table top as a box whose top face lies at `top_z_m`."""
    T = np.eye(4)
    T[:3, 3] = [center_xy_m[0], center_xy_m[1], top_z_m - thickness_m / 2]
    return BoxObstacle(name, T, np.array([half_size_xy_m[0], half_size_xy_m[1], thickness_m / 2]))


@dataclass(frozen=True)
class CollisionMode:
    """What the hand and palm hold while a configuration is checked.

    hand_rad     (6,) hand driver angles (rad, RH56 order), e.g. open or the grasp's closure
    attached     name of the known object carried in the palm, or None
    T_palm_obj   (4, 4) pose of the carried object in the palm frame (inverse of the grasp's
                 T_obj_palm); required when `attached` is set
    ignored      objects not checked at all (objects riding in the carried one)
    hand_only    objects the hand (palm, fingers and the flange) may touch and enter, and the rest
                 of the arm may not (the one the hand is closing on: a forearm through it is a
                 collision, checked without the clearance margin)
    placed       (name, T_world_obj) of movable objects that are no longer where the model has
                 them (an object after it was carried and released)
    carried_may_touch  objects the carried object may touch (a skill's targets: the peg a hammer
                 strikes, the dustpan a broom sweeps into); the robot is still checked against
                 them, the hand without the clearance margin (it may come as close as touching)
    carried_rests_on  objects the carried object rests on where it is picked up or put down (None:
                 every obstacle): only against these may it penetrate `attached_tolerance_m`; it
                 keeps the model's `carried_clearance_m` from every other obstacle
    tip_contact  supports the hand's fingertips (distal phalanges) may touch, down to the model's
                 `tip_contact_depth_m`; the rest of the robot keeps its clearance from them
    hand_near    objects (not supports) the hand is already inside the clearance margin of where
                 the robot stands (`PlanningModel.hand_within_margin` at a transit's start): the
                 hand may come as close as touching them, never into them, so that it can leave
    """

    hand_rad: np.ndarray
    attached: str | None = None
    T_palm_obj: np.ndarray | None = None
    ignored: frozenset[str] = field(default_factory=frozenset)
    hand_only: frozenset[str] = field(default_factory=frozenset)
    placed: tuple[tuple[str, np.ndarray], ...] = ()
    carried_may_touch: frozenset[str] = field(default_factory=frozenset)
    carried_rests_on: frozenset[str] | None = None
    tip_contact: frozenset[str] = field(default_factory=frozenset)
    hand_near: frozenset[str] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        hand = np.array(self.hand_rad, dtype=np.float64)
        if hand.shape != (6,) or not np.all(np.isfinite(hand)):
            raise MotionError(f"collision mode: hand_rad must be 6 finite angles, got {hand.tolist()}")
        hand.setflags(write=False)
        object.__setattr__(self, "hand_rad", hand)
        if self.attached is not None:
            if self.T_palm_obj is None:
                raise MotionError(f"collision mode: carrying '{self.attached}' needs T_palm_obj")
            object.__setattr__(self, "T_palm_obj", _check_transform(self.T_palm_obj, "T_palm_obj"))
        object.__setattr__(self, "ignored", frozenset(self.ignored))
        object.__setattr__(self, "hand_only", frozenset(self.hand_only))
        if self.attached is not None and self.attached in self.hand_only:
            raise MotionError(f"collision mode: '{self.attached}' is carried; hand_only names what the hand closes on")
        object.__setattr__(self, "carried_may_touch", frozenset(self.carried_may_touch))
        object.__setattr__(self, "tip_contact", frozenset(self.tip_contact))
        object.__setattr__(self, "hand_near", frozenset(self.hand_near))
        if self.carried_rests_on is not None:
            object.__setattr__(self, "carried_rests_on", frozenset(self.carried_rests_on))
        object.__setattr__(
            self, "placed", tuple((str(n), _check_transform(T, f"placed '{n}'")) for n, T in self.placed)
        )


@dataclass(frozen=True)
class Collision:
    """The first offending pair of a configuration: two geom labels and their signed distance (m)."""

    geom_a: str
    geom_b: str
    distance_m: float

    @property
    def reason(self) -> str:
        return f"collision:{self.geom_a}/{self.geom_b}"


class PlanningModel:
    """A compiled planning model with its own MjData; not thread-safe (one per thread).

    Attributes: `model`, `data`, `limits` (ArmLimits), `home_q_arm_rad` (7,), `open_hand_rad`
    (6,), `T_world_base` (4, 4), `clearance_m`, `attached_tolerance_m`, `obstacle_names`,
    `support_clearance_m` (obstacle name -> its own clearance, for supports), `carried_clearance_m`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        T_world_base: np.ndarray,
        obstacle_names: Sequence[str],
        movable_names: Sequence[str],
        limits: ArmLimits,
        clearance_m: float,
        attached_tolerance_m: float,
        support_clearance_m: dict[str, float] | None = None,
        carried_clearance_m: float = 0.0,
        tip_contact_depth_m: float = TIP_CONTACT_DEPTH_M,
    ):
        self.model = model
        self.data = mujoco.MjData(model)
        self.T_world_base = T_world_base.copy()
        self.obstacle_names = tuple(obstacle_names)
        self.movable_names = tuple(movable_names)
        self.limits = limits
        self.clearance_m = float(clearance_m)
        self.attached_tolerance_m = float(attached_tolerance_m)
        self.support_clearance_m = dict(support_clearance_m or {})
        self.carried_clearance_m = float(carried_clearance_m)
        self.tip_contact_depth_m = float(tip_contact_depth_m)
        self.home_q_arm_rad = np.array(HOME_QPOS_ARM, dtype=np.float64)
        ranges = driver_ranges_rad()
        self.open_hand_rad = ranges[:, 0].copy()
        self.closed_hand_rad = ranges[:, 1].copy()

        m = model
        jids = [_id(m, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + n) for n in ARM_JOINT_NAMES]
        self.arm_qpos_adr = m.jnt_qposadr[jids].copy()
        self.arm_dof_adr = m.jnt_dofadr[jids].copy()
        self._hand_qpos_adr = {
            j.robosuite_joint: int(m.jnt_qposadr[_id(m, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + HAND_PREFIX + j.robosuite_joint)])
            for j in HAND_JOINTS
        }
        self.palm_site_id = _id(m, mujoco.mjtObj.mjOBJ_SITE, ROBOT_PREFIX + PALM_SITE)
        base_id = _id(m, mujoco.mjtObj.mjOBJ_BODY, ROBOT_PREFIX + BASE_BODY)
        hand_root = _id(m, mujoco.mjtObj.mjOBJ_BODY, ROBOT_PREFIX + HAND_PREFIX + "right_hand")
        self.robot_body_ids = frozenset(_subtree(m, base_id))
        # The hand with the flange it is bolted to (link7 moves with the palm, rigidly).
        flange = _id(m, mujoco.mjtObj.mjOBJ_BODY, ROBOT_PREFIX + FLANGE_BODY)
        self.hand_body_ids = frozenset(_subtree(m, hand_root)) | {flange}
        self.distal_body_ids = frozenset(b for b in self.hand_body_ids if m.body(b).name.endswith(DISTAL_BODY_SUFFIX))
        self.robot_geom_ids = np.array(
            [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in self.robot_body_ids and m.geom_contype[g]]
        )
        self._arm_geom_ids = [int(g) for g in self.robot_geom_ids if int(m.geom_bodyid[g]) not in self.hand_body_ids]
        self._obstacle_geoms: dict[str, np.ndarray] = {}
        self._object_of_body: dict[int, str] = {}
        for name in self.obstacle_names:
            bid = _id(m, mujoco.mjtObj.mjOBJ_BODY, "obstacle/" + name)
            self._object_of_body[bid] = name
            self._obstacle_geoms[name] = np.flatnonzero(m.geom_bodyid == bid)
        self._labels = [self._label(g) for g in range(m.ngeom)]
        self._mocap_id = {
            name: int(m.body_mocapid[_id(m, mujoco.mjtObj.mjOBJ_BODY, "obstacle/" + name)]) for name in self.movable_names
        }
        self._mocap_home = (self.data.mocap_pos.copy(), self.data.mocap_quat.copy())
        self._aabb_centre = m.geom_aabb[:, :3].copy()
        self._aabb_half = m.geom_aabb[:, 3:].copy()
        self._rbound = m.geom_rbound.astype(np.float64)
        self._carried_cache: dict = {}
        self._default_contype = m.geom_contype.copy()
        self._default_conaffinity = m.geom_conaffinity.copy()
        self._mode_key: tuple | None = None
        self._mode: CollisionMode | None = None
        self._default_mode: CollisionMode | None = None
        self.excluded_body_pairs: frozenset[tuple[int, int]] = frozenset()
        self.excluded_body_pairs = self._touching_at_home()

    # --- kinematics ---------------------------------------------------------------------

    def T_world_palm(self, q_arm_rad: np.ndarray) -> np.ndarray:
        """(4, 4) palm pose at an arm configuration (the hand's joints do not move the palm)."""
        self.data.qpos[self.arm_qpos_adr] = q_arm_rad
        mujoco.mj_kinematics(self.model, self.data)
        return self._palm_pose()

    def default_mode(self) -> CollisionMode:
        """Open hand, nothing carried, nothing ignored."""
        if self._default_mode is None:
            self._default_mode = CollisionMode(self.open_hand_rad)
        return self._default_mode

    def set_configuration(self, q_arm_rad: np.ndarray, mode: CollisionMode) -> None:
        """Put arm, hand and carried object of `mode` in `data` (kinematics only, no collision)."""
        self._apply_mode(mode)
        self.data.qpos[self.arm_qpos_adr] = q_arm_rad
        mujoco.mj_kinematics(self.model, self.data)
        if mode.attached is not None:
            # The carried object is a mocap body: place it from the palm, then recompute.
            T_world_obj = self._palm_pose() @ mode.T_palm_obj
            mocap = self._mocap_id[mode.attached]
            self.data.mocap_pos[mocap] = T_world_obj[:3, 3]
            self.data.mocap_quat[mocap] = _mat_to_quat(T_world_obj[:3, :3])
            mujoco.mj_kinematics(self.model, self.data)

    # --- collision ----------------------------------------------------------------------

    def first_collision(self, q_arm_rad: np.ndarray, mode: CollisionMode | None = None) -> Collision | None:
        """The worst offending geom pair at `q_arm_rad` (7,) under `mode`, or None when free.

        "Worst" is the pair deepest under its own threshold, so the answer does not depend on
        MuJoCo's contact order.
        """
        mode = self.default_mode() if mode is None else mode
        self.set_configuration(q_arm_rad, mode)
        mujoco.mj_collision(self.model, self.data)
        hit = self._worst_contact(mode)
        if hit is None and mode.attached is not None:
            hit = self._carried_hit(mode)
        return hit

    def is_free(self, q_arm_rad: np.ndarray, mode: CollisionMode | None = None) -> bool:
        """Within joint limits and collision-free."""
        if self.limits.first_violation(q_arm_rad) is not None:
            return False
        return self.first_collision(q_arm_rad, mode) is None

    def hand_within_margin(self, q_arm_rad: np.ndarray, mode: CollisionMode) -> frozenset[str]:
        """The obstacles (not supports) that the hand at `q_arm_rad` under `mode` is closer to than
        the clearance margin without touching them: where a robot stands beside a bin, what a
        transit from there may name in `CollisionMode.hand_near` to leave. Empty when anything
        else is wrong there (a touch, the arm inside a margin): such a start stays a collision."""
        self.set_configuration(q_arm_rad, mode)
        mujoco.mj_collision(self.model, self.data)
        m = self.model
        near: set[str] = set()
        for con, g1, g2, _ in self._hits(mode):
            b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
            hand, obj = (b1, self._object_of_body.get(b2)) if b1 in self.hand_body_ids else \
                (b2, self._object_of_body.get(b1))
            if hand not in self.hand_body_ids or obj is None or obj == mode.attached or \
                    obj in self.support_clearance_m or con.dist <= 0.0:
                return frozenset()
            near.add(obj)
        return frozenset(near)

    def supports(self) -> frozenset[str]:
        """The obstacles checked as supports (the table): what `CollisionMode.tip_contact` may name."""
        return frozenset(self.support_clearance_m)

    def min_clearance_m(
        self, q_arm_rad: np.ndarray, mode: CollisionMode | None = None, distmax_m: float = 0.2
    ) -> float:
        """Smallest distance (m) between a robot geom (or the carried object) and an obstacle
        that is checked under `mode`; `distmax_m` when nothing is that close."""
        mode = self.default_mode() if mode is None else mode
        self.set_configuration(q_arm_rad, mode)
        m = self.model
        movers = [g for g in self.robot_geom_ids if m.body_weldid[m.geom_bodyid[g]] != 0]
        if mode.attached is not None:
            movers += list(self._obstacle_geoms[mode.attached])
        best = float(distmax_m)
        for name in self.obstacle_names:
            if name == mode.attached or name in mode.ignored:
                continue
            near = [g for g in movers if int(self.model.geom_bodyid[g]) not in self.hand_body_ids] \
                if name in mode.hand_only else movers
            for g_obs in self._obstacle_geoms[name]:
                for g in near:
                    d = mujoco.mj_geomDistance(self.model, self.data, int(g), int(g_obs), best, None)
                    best = min(best, float(d))
        return best

    def touching_obstacles(self, name: str, T_world_obj: np.ndarray, within_m: float) -> frozenset[str]:
        """The obstacles (by name) that the movable object `name`, put at `T_world_obj`, comes within
        `within_m` of (penetrating counts): what it rests on there. The robot is not asked."""
        if name not in self._mocap_id:
            raise MotionError(f"touching_obstacles: '{name}' is not a movable known object (movable: {list(self.movable_names)})")
        T = _check_transform(T_world_obj, "T_world_obj")
        m, d = self.model, self.data
        mocap = self._mocap_id[name]
        saved = d.mocap_pos[mocap].copy(), d.mocap_quat[mocap].copy()
        d.mocap_pos[mocap] = T[:3, 3]
        d.mocap_quat[mocap] = _mat_to_quat(T[:3, :3])
        mujoco.mj_kinematics(m, d)
        out = set()
        for other in self.obstacle_names:
            if other == name:
                continue
            if any(mujoco.mj_geomDistance(m, d, int(g), int(o), within_m + 1e-6, None) <= within_m
                   for g in self._obstacle_geoms[name] for o in self._obstacle_geoms[other]):
                out.add(other)
        d.mocap_pos[mocap], d.mocap_quat[mocap] = saved
        mujoco.mj_kinematics(m, d)
        self._mode, self._mode_key = None, None  # the next query re-applies its mode
        return frozenset(out)

    def resting_on(self, name: str, T_world_obj_traj: np.ndarray) -> frozenset[str]:
        """What the movable object `name` rests on where a trajectory (T, 4, 4) picks it up and puts
        it down: the obstacles within `attached_tolerance_m` of it at the first and the last pose
        (`CollisionMode.carried_rests_on` of its carry)."""
        tol = self.attached_tolerance_m
        return self.touching_obstacles(name, T_world_obj_traj[0], tol) | self.touching_obstacles(name, T_world_obj_traj[-1], tol)

    # --- helpers ------------------------------------------------------------------------

    def _apply_mode(self, mode: CollisionMode) -> None:
        if mode is self._mode:
            return
        key = (mode.hand_rad.tobytes(), mode.attached, mode.ignored, tuple((n, T.tobytes()) for n, T in mode.placed))
        self._mode = mode
        if key == self._mode_key:
            return
        self._mode_key = key
        angles = coupled_joint_angles(np.asarray(mode.hand_rad))
        for joint, adr in self._hand_qpos_adr.items():
            self.data.qpos[adr] = angles[joint]
        self.data.mocap_pos[:] = self._mocap_home[0]
        self.data.mocap_quat[:] = self._mocap_home[1]
        for name, T in mode.placed:
            if name not in self._mocap_id:
                raise MotionError(f"collision mode: '{name}' is not a movable known object (movable: {list(self.movable_names)})")
            self.data.mocap_pos[self._mocap_id[name]] = T[:3, 3]
            self.data.mocap_quat[self._mocap_id[name]] = _mat_to_quat(T[:3, :3])
        m = self.model
        m.geom_contype[:] = self._default_contype
        m.geom_conaffinity[:] = self._default_conaffinity
        for name in mode.ignored:
            if name not in self._obstacle_geoms:
                raise MotionError(f"collision mode: unknown object '{name}' (known: {list(self.obstacle_names)})")
            m.geom_contype[self._obstacle_geoms[name]] = 0
            m.geom_conaffinity[self._obstacle_geoms[name]] = 0
        if mode.attached is not None:
            if mode.attached not in self.movable_names:
                raise MotionError(
                    f"collision mode: '{mode.attached}' is not a movable known object (movable: {list(self.movable_names)})"
                )
            # The carried object is checked by `_carried_hit` alone: MuJoCo would spend its time on
            # the hand's contacts with it, which are all allowed.
            m.geom_contype[self._obstacle_geoms[mode.attached]] = 0
            m.geom_conaffinity[self._obstacle_geoms[mode.attached]] = 0

    def _hits(self, mode: CollisionMode) -> Iterator[tuple[Any, int, int, float]]:
        """The contacts of the last `mj_collision` closer than their pair's threshold under `mode`:
        (contact, geom1, geom2, threshold) each."""
        d = self.data
        for i in range(d.ncon):
            con = d.contact[i]
            if con.exclude != 0:
                continue
            g1, g2 = int(con.geom1), int(con.geom2)
            threshold = self._threshold(g1, g2, mode)
            if threshold is not None and con.dist < threshold:
                yield con, g1, g2, threshold

    def _worst_contact(self, mode: CollisionMode) -> Collision | None:
        worst: tuple[float, int, int, float] | None = None
        for con, g1, g2, threshold in self._hits(mode):
            depth = float(con.dist) - threshold
            if worst is None or depth < worst[0]:
                worst = (depth, g1, g2, float(con.dist))
        if worst is None:
            return None
        a, b = sorted((self._labels[worst[1]], self._labels[worst[2]]))
        return Collision(a, b, worst[3])

    def _carried_hit(self, mode: CollisionMode) -> Collision | None:
        """The carried object against the arm (not the hand) and the other obstacles, as geom
        distances: MuJoCo never collides a mocap body with a static one (both are welded to the
        world), and its contacts with the hand are all allowed. A bounding-sphere test against each
        geom's oriented box (all pairs at once) skips the pairs that are far apart."""
        m, d = self.model, self.data
        carried, others, labels, limits = self._carried_pairs(mode)
        if not len(others):
            return None
        xmat = d.geom_xmat[others].reshape(-1, 3, 3)
        centre, half = self._aabb_centre[others], self._aabb_half[others]
        reach = max(float(limits.max()), 0.0)  # a positive limit is a clearance: look that much farther
        # every (carried geom, other geom) pair at once: the carried geom's centre in the other's
        # box frame, its distance outside the box against the carried geom's bounding sphere
        offset = d.geom_xpos[carried][:, None, :] - d.geom_xpos[others][None, :, :]  # (C, O, 3)
        local = np.einsum("nji,cnj->cni", xmat, offset) - centre[None]
        outside = np.maximum(np.abs(local) - half[None], 0.0)
        near = np.einsum("cni,cni->cn", outside, outside) <= ((self._rbound[carried] + reach) ** 2)[:, None]
        for c, k in zip(*np.nonzero(near)):  # row-major: each carried geom's pairs in turn, as listed
            g = int(carried[c])
            dist = mujoco.mj_geomDistance(m, d, g, int(others[k]), 0.01, None)
            if dist < limits[k]:
                a, b = sorted((mode.attached, labels[k]))
                return Collision(a, b, float(dist))
        return None

    def _carried_pairs(self, mode: CollisionMode) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
        """(carried geoms, geoms it is checked against, their labels, their distance limits), cached per mode."""
        key = (mode.attached, mode.ignored, mode.carried_may_touch, mode.carried_rests_on)
        cached = self._carried_cache.get(key)
        if cached is None:
            arm = list(self._arm_geom_ids)
            others, labels, limits = arm[:], [self._labels[g] for g in arm], [0.0] * len(arm)
            for name in self.obstacle_names:
                if name != mode.attached and name not in mode.ignored and name not in mode.carried_may_touch:
                    rests = mode.carried_rests_on is None or name in mode.carried_rests_on
                    for g in self._obstacle_geoms[name]:
                        others.append(int(g))
                        labels.append(name)
                        limits.append(-self.attached_tolerance_m if rests else self.carried_clearance_m)
            cached = (np.asarray(self._obstacle_geoms[mode.attached], dtype=int), np.asarray(others, dtype=int), labels,
                      np.asarray(limits))
            self._carried_cache[key] = cached
        return cached

    def _threshold(self, g1: int, g2: int, mode: CollisionMode) -> float | None:
        """Distance under which the pair is a hit, or None when the pair is not checked."""
        m = self.model
        b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
        r1, r2 = b1 in self.robot_body_ids, b2 in self.robot_body_ids
        if r1 and r2:
            if b1 in self.hand_body_ids and b2 in self.hand_body_ids:
                return None
            if (min(b1, b2), max(b1, b2)) in self.excluded_body_pairs:
                return None
            return 0.0
        o1, o2 = self._object_of_body.get(b1), self._object_of_body.get(b2)
        carried = mode.attached
        if r1 or r2:
            robot_body, obj = (b1, o2) if r1 else (b2, o1)
            if obj == carried or obj in mode.hand_only:
                return None if robot_body in self.hand_body_ids else 0.0
            if obj in mode.tip_contact and robot_body in self.distal_body_ids and obj in self.support_clearance_m:
                return -self.tip_contact_depth_m
            if obj in mode.carried_may_touch and robot_body in self.hand_body_ids and obj not in self.support_clearance_m:
                return 0.0  # the hand works at the skill's targets (over a dustpan's lip): no margin, no penetration
            if obj in mode.hand_near and robot_body in self.hand_body_ids and obj not in self.support_clearance_m:
                return 0.0  # the hand starts inside the margin (a bin beside home): it may leave, not touch
            return self.support_clearance_m.get(obj, self.clearance_m)
        if carried is not None and carried in (o1, o2):
            return -self.attached_tolerance_m
        return None

    def _touching_at_home(self) -> frozenset[tuple[int, int]]:
        """Robot body pairs in contact at the home pose, open or closed hand: permanently excluded."""
        pairs: set[tuple[int, int]] = set()
        m = self.model
        for hand in (self.open_hand_rad, self.closed_hand_rad):
            self.set_configuration(self.home_q_arm_rad, CollisionMode(hand))
            mujoco.mj_collision(m, self.data)
            for i in range(self.data.ncon):
                con = self.data.contact[i]
                b1, b2 = int(m.geom_bodyid[con.geom1]), int(m.geom_bodyid[con.geom2])
                if b1 in self.robot_body_ids and b2 in self.robot_body_ids and con.dist < 0:
                    pairs.add((min(b1, b2), max(b1, b2)))
        return frozenset(pairs)

    def _palm_pose(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self.palm_site_id].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.palm_site_id]
        return T

    def _label(self, g: int) -> str:
        """A geom's name in reasons: the robot body it belongs to, or the obstacle's name."""
        m = self.model
        bid = int(m.geom_bodyid[g])
        if bid in self._object_of_body:
            return self._object_of_body[bid]
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, bid) or f"body{bid}"
        return name.removeprefix(ROBOT_PREFIX).removeprefix(HAND_PREFIX)


def build_planning_model(
    obstacles: Sequence[Obstacle],
    T_world_base: np.ndarray,
    clearance_m: float = 0.01,
    attached_tolerance_m: float = 0.003,
    limits: ArmLimits | None = None,
    supports: Sequence[str] = SUPPORT_NAMES,
    support_clearance_m: float = SUPPORT_CLEARANCE_M,
    carried_clearance_m: float = CARRIED_CLEARANCE_M,
) -> PlanningModel:
    """Compile the robot (collision geometry only) with `obstacles` into a `PlanningModel`.

    `T_world_base` (4, 4): the arm's base in the world. Fixed known objects and boxes are static;
    the other known objects are mocap bodies so that one of them can be carried. Visual-only
    geoms are dropped (they cost compile time and never collide). `supports`: names of fixed
    obstacles checked with `support_clearance_m` instead of `clearance_m` (a name not among the
    obstacles is ignored). `carried_clearance_m`: what a carried object keeps from the obstacles it
    does not rest on (under a mode that names them, `CollisionMode.carried_rests_on`).
    """
    T_base = _check_transform(T_world_base, "T_world_base")
    if min(clearance_m, attached_tolerance_m, support_clearance_m, carried_clearance_m) < 0:
        raise MotionError("clearance_m, attached_tolerance_m, support_clearance_m and carried_clearance_m must be non-negative")
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        raise MotionError(f"obstacles: duplicate names {names}")

    spec = mujoco.MjSpec()
    spec.modelname = "zerodex_planning"
    spec.compiler.degree = False
    robot = build_robot_description()
    for geom in list(robot.geoms):
        if geom.contype == 0 and geom.conaffinity == 0:
            robot.delete(geom)
    used = {g.meshname for g in robot.geoms}
    for mesh in list(robot.meshes):
        if mesh.name not in used:
            robot.delete(mesh)
    for geom in robot.geoms:
        geom.contype, geom.conaffinity = ROBOT_CONTYPE, ROBOT_CONAFFINITY
        geom.margin = 0.0
    # Contacts inside the hand are never checked: exclude them in MuJoCo so it skips them.
    hand_bodies = [b.name for b in robot.bodies if b.name.startswith(HAND_PREFIX) and len(b.geoms)]
    for i, a in enumerate(hand_bodies):
        for b in hand_bodies[i + 1:]:
            robot.add_exclude(bodyname1=a, bodyname2=b)
    spec.option.integrator = robot.option.integrator
    frame = spec.worldbody.add_frame(pos=T_base[:3, 3], quat=_mat_to_quat(T_base[:3, :3]))
    frame.attach_body(robot.body(BASE_BODY), ROBOT_PREFIX, "")

    fixed_names = {o.name for o in obstacles if isinstance(o, BoxObstacle) or getattr(o, "fixed", False)}
    support_of = {name: float(support_clearance_m) for name in supports if name in fixed_names}
    movable = []
    for obs in obstacles:
        if isinstance(obs, BoxObstacle):
            T, fixed = obs.T_world_box, True
        elif isinstance(obs, KnownObject):
            T, fixed = obs.T_world_obj, obs.fixed
        else:
            raise MotionError(f"obstacles: expected BoxObstacle or KnownObject, got {type(obs).__name__}")
        body = spec.worldbody.add_body(name="obstacle/" + obs.name, pos=T[:3, 3], quat=_mat_to_quat(T[:3, :3]))
        if not fixed:
            body.mocap = True
            movable.append(obs.name)
        geoms = []
        if isinstance(obs, BoxObstacle):
            geom = body.add_geom(name="obstacle/" + obs.name)
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = obs.half_extents_m
            geoms.append(geom)
        else:
            for i, piece in enumerate(collision_pieces(obs.mesh_obj)):
                mesh = spec.add_mesh(name=f"mesh/{obs.name}" + (f"/{i}" if i else ""))
                mesh.uservert = np.asarray(piece.vertices, dtype=np.float64).reshape(-1).tolist()
                mesh.userface = np.asarray(piece.faces, dtype=np.int64).reshape(-1).tolist()
                geom = body.add_geom(name=f"obstacle/{obs.name}" + (f"/{i}" if i else ""))
                geom.type = mujoco.mjtGeom.mjGEOM_MESH
                geom.meshname = mesh.name
                geoms.append(geom)
        for geom in geoms:
            geom.contype, geom.conaffinity = OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY
            geom.margin = support_clearance_m if obs.name in support_of else clearance_m
            geom.rgba = [0.6, 0.6, 0.65, 1.0]
        if fixed and _supports_base(_world_bounds(obs), T_base):
            # The surface the arm stands on always touches link1 (which spins on the base).
            spec.add_exclude(bodyname1=ROBOT_PREFIX + FIRST_LINK_BODY, bodyname2=body.name)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise MotionError(f"planning model: MuJoCo cannot compile it: {exc}") from exc

    if limits is None:
        jids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + n) for n in ARM_JOINT_NAMES]
        limits = ArmLimits(
            lower_rad=model.jnt_range[jids, 0],
            upper_rad=model.jnt_range[jids, 1],
            velocity_rad_s=np.array(XARM7_VELOCITY_LIMIT_RAD_S),
            acceleration_rad_s2=np.array(XARM7_ACCELERATION_LIMIT_RAD_S2),
            skill_acceleration_rad_s2=np.array(XARM7_SKILL_ACCELERATION_LIMIT_RAD_S2),
        )
    else:  # the IK's joint limits are the model's: make them the given ones
        jids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + n) for n in ARM_JOINT_NAMES]
        model.jnt_range[jids, 0] = limits.lower_rad
        model.jnt_range[jids, 1] = limits.upper_rad
    return PlanningModel(model, T_base, names, movable, limits, clearance_m, attached_tolerance_m, support_of,
                         carried_clearance_m)


MAX_COLLISION_PIECES = 8
"""A known object collides as at most this many convex hulls: each piece is a mesh geom that every
collision query pays for. One of up to this many connected pieces collides piece by piece (a
dustpan's floor, lip, walls and handle leave the pan open above its floor); one of more (a bin's
85 wall strips, a pot's 55 pieces) as the hulls of this many groups of neighbouring pieces
(`group_pieces`), which leave most of a pot's or a bin's inside open where one hull of the whole
would fill it."""


def collision_pieces(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """The meshes a known object collides as in the planning model (each as its convex hull): its
    connected pieces (with 4 vertices or more) when it has 2 to `MAX_COLLISION_PIECES` of them,
    the groups of `group_pieces` when it has more, else the whole mesh. Each hull holds the pieces
    it stands for, so the model never leaves out what the mesh has."""
    pieces = connected_pieces(mesh)
    if len(pieces) < 2:
        return [mesh]
    if len(pieces) <= MAX_COLLISION_PIECES:
        return pieces
    return [trimesh.util.concatenate(g) for g in group_pieces(pieces, MAX_COLLISION_PIECES)]


def group_pieces(pieces: Sequence[trimesh.Trimesh], count: int, iterations: int = 20) -> list[list[trimesh.Trimesh]]:
    """`pieces` in at most `count` groups of neighbours: k-means of the pieces' bounding-box centres
    (farthest-point start from the first piece, Lloyd iterations), every group non-empty; the same
    pieces give the same groups."""
    if count < 1:
        raise MotionError(f"group_pieces: count must be >= 1, got {count}")
    centres = np.array([0.5 * (p.bounds[0] + p.bounds[1]) for p in pieces])
    means = centres[farthest_point_indices(centres, min(count, len(pieces)), start=0)]
    k = len(means)
    label = np.zeros(len(pieces), dtype=int)
    for _ in range(iterations):
        label = np.argmin(np.linalg.norm(centres[:, None, :] - means[None], axis=2), axis=1)
        moved = np.array([centres[label == j].mean(axis=0) if np.any(label == j) else means[j] for j in range(k)])
        if np.allclose(moved, means):
            break
        means = moved
    return [[pieces[i] for i in np.flatnonzero(label == j)] for j in range(k) if np.any(label == j)]


def _world_bounds(obs: Obstacle) -> np.ndarray:
    """(2, 3) world axis-aligned bounds of an obstacle."""
    if isinstance(obs, BoxObstacle):
        h = obs.half_extents_m
        corners = np.array([[sx * h[0], sy * h[1], sz * h[2], 1.0] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = (obs.T_world_box @ corners.T).T[:, :3]
    else:
        pts = obs.mesh_world().vertices
    return np.stack([pts.min(axis=0), pts.max(axis=0)])


def _supports_base(bounds_world: np.ndarray, T_world_base: np.ndarray, tolerance_m: float = 0.01) -> bool:
    """True when an obstacle's top lies at the base's height and spans the base's origin."""
    p = T_world_base[:3, 3]
    lo, hi = bounds_world
    return bool(abs(hi[2] - p[2]) <= tolerance_m and lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1])


def _check_transform(T: np.ndarray, what: str) -> np.ndarray:
    try:
        return rigid_transform(T, what)
    except GeometryError as exc:
        raise MotionError(str(exc)) from None


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise MotionError(f"planning model: no {obj.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return int(i)


def _subtree(model: mujoco.MjModel, root: int) -> list[int]:
    out = []
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root:
            a = int(model.body_parentid[a])
        if a == root:
            out.append(b)
    return out


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


