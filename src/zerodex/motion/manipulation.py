"""One grasp, one object trajectory -> a whole arm-hand plan, or the segment that made it fail.

`plan_manipulation(model, object_name, grasp, T_world_obj_traj, dt_s)` plans, cheapest
rejection first:
    carry     tracking IK of T_world_palm(t) = T_world_obj(t) @ T_obj_palm with the hand closed
              and the object attached (its first, middle and last waypoints first)
    approach  pregrasp -> grasp along the grasp's approach direction, hand open; the hand may touch
              the object, the arm behind it may not (`CollisionMode.hand_only`)
    retreat   release pose -> straight back out the same way, hand open; the released object where
              it was put, the same way
    transit   start -> pregrasp (the object checked where it stands; the open hand may come as
              close as touching an object whose margin it starts inside, `CollisionMode.hand_near`)
    return    retreat end -> start (the object checked where it was placed)
then times every segment (toppra for free ones; the carry keeps its timing when binding), adds
the close and release holds, and re-checks every timed segment densely under its own collision
mode.

Fingertips on the table: an object lying low on the table is picked with the fingertips on the
table top beside it (`grasp.pinch`). The hand's distal phalanges may therefore touch the supports
(`CollisionMode.tip_contact`, at most `PlanningModel.tip_contact_depth_m` deep) only near the pick:
in the approach's last `ManipulationSettings.tip_approach_m` (1 cm) of palm travel, in the close,
and in the carry's first waypoints until the palm has risen `tip_lift_m` (2 cm) above where it
grasped (`ManipulationSettings.tips_at_release` adds the release and the retreat's first
`tip_approach_m`, for a press that ends on the table). Everything else (transit, the rest of the
approach and the carry, the release, the retreat, the return) keeps the strict support clearance,
and the waypoints outside those stretches are re-checked under the strict mode. Obstacles are
compiled into `model` (see `build_planning_model`), since compiling a MuJoCo model costs about a
second and a scene serves every grasp.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from zerodex.motion.approach import APPROACH_DISTANCE_M, approach_poses, retreat_poses
from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.plan import GraspCandidate, MotionPlan, Segment
from zerodex.motion.robot_model import ArmLimits, CollisionMode, PlanningModel
from zerodex.motion.timing import CONTROL_RATE_HZ, TimedTrajectory, time_binding, time_free_path
from zerodex.motion.tracking_ik import JointTrajectory, TrackingTolerances, track_palm_poses
from zerodex.motion.transit import TransitSettings, check_path_densely, plan_transit


HAND_RAMP_SPEED_RAD_S = 1.5
"""How fast (rad/s of driver angle) a plan ramps the hand's command in the close and the release.
Measured in the simulated hand (`zerodex.sim`, free air, a step command): the flexion drivers move
at most 2.35 rad/s (fully open to fully closed in 0.69 s), the thumb's bend 2.3 rad/s; a command
ramped faster than that leaves the fingers behind it, and the carry lifts before they hold (seen on
cluttered_precise_pick_place tuning seed 102: a 0.5 s close of 1.43 rad left the middle finger
0.33 rad short of its command when the mug rose). 1.5 rad/s keeps a third in reserve."""
HAND_SETTLE_S = 0.2
"""Added to the close and the release beyond the ramp: the fingers catch up and press (or let go)."""


JOIN_TOLERANCE_RAD = 1e-6
"""Largest joint difference (rad) between a segment's last configuration and the next one's first."""


@dataclass(frozen=True)
class ManipulationSettings:
    """approach/retreat distances (m), the least close/release hold times (s; each lasts at least
    its hand's largest driver travel / `hand_speed_rad_s` + `hand_settle_s`), whether the carry's
    timing is binding (a skill) or free (a transfer, re-timed), the IK tolerances, the transit
    planner's settings, the control rate, the dense re-check resolution (rad), the share of the
    joint velocity and acceleration limits the approach and the retreat may use (slow near contact),
    and the share of the acceleration limits the free segments that hold the object (the carry, the
    put-down) may use: their accelerations load the grasp beyond the object's weight, which is what
    the validation tests. release_at_end False: the plan ends holding the object at the
    trajectory's last pose (a pour whose effect is the tilted kettle over the mug): no release,
    retreat or return. tips_at_release: the release, and the retreat until the palm has backed off
    `tip_approach_m`, may have the fingertips on the supports as the close and the approach's last
    stretch may (a press that drags a wrapper along the table ends with them there); else those
    keep the strict support clearance."""

    approach_distance_m: float = APPROACH_DISTANCE_M
    retreat_distance_m: float = APPROACH_DISTANCE_M
    close_duration_s: float = 0.5
    release_duration_s: float = 0.5
    carry_binding: bool = False
    tolerances: TrackingTolerances = field(default_factory=TrackingTolerances)
    transit: TransitSettings = field(default_factory=TransitSettings)
    control_rate_hz: float = CONTROL_RATE_HZ
    dense_step_rad: float = 0.005
    return_to_start: bool = True
    release_at_end: bool = True
    approach_speed_share: float = 0.25
    carry_acceleration_share: float = 0.5
    tip_approach_m: float = 0.01
    tip_lift_m: float = 0.02
    tips_at_release: bool = False
    hand_speed_rad_s: float = HAND_RAMP_SPEED_RAD_S
    hand_settle_s: float = HAND_SETTLE_S

    def __post_init__(self) -> None:
        if not (np.isfinite(self.hand_speed_rad_s) and self.hand_speed_rad_s > 0):
            raise MotionError(f"manipulation settings: hand_speed_rad_s must be > 0, got {self.hand_speed_rad_s}")
        for name in ("approach_speed_share", "carry_acceleration_share"):  # shares of the limits
            v = getattr(self, name)
            if not (np.isfinite(v) and 0 < v <= 1):
                raise MotionError(f"manipulation settings: {name} must be in (0, 1], got {v}")
        for name in ("close_duration_s", "release_duration_s", "hand_settle_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise MotionError(f"manipulation settings: {name} must be >= 0, got {v}")

    def hand_ramp_s(self, hand_from_rad: np.ndarray, hand_to_rad: np.ndarray, least_s: float) -> float:
        """How long a hold that moves the hand from one command to another lasts (s): at least
        `least_s`, and long enough for its largest driver travel at `hand_speed_rad_s`, plus
        `hand_settle_s`."""
        travel = float(np.max(np.abs(np.asarray(hand_to_rad, dtype=np.float64) - np.asarray(hand_from_rad, dtype=np.float64))))
        return max(float(least_s), travel / self.hand_speed_rad_s + self.hand_settle_s)

    def approach_limits(self, limits: ArmLimits) -> ArmLimits:
        """`limits` with speed and acceleration scaled by `approach_speed_share`: how the approach,
        the retreat and a recovery's lift, which move the hand by an object, are timed."""
        share = self.approach_speed_share
        return replace(limits, velocity_rad_s=limits.velocity_rad_s * share,
                       acceleration_rad_s2=limits.acceleration_rad_s2 * share)


def plan_manipulation(
    model: PlanningModel,
    object_name: str,
    grasp: GraspCandidate,
    T_world_obj_traj: np.ndarray,
    dt_s: float,
    q_start_rad: np.ndarray | None = None,
    settings: ManipulationSettings = ManipulationSettings(),
    seed: int = 0,
    binding_range: tuple[int, int] | None = None,
    riders: frozenset[str] = frozenset(),
    tool_contacts: frozenset[str] = frozenset(),
) -> MotionPlan | Infeasible:
    """Plan picking `object_name` with `grasp` and moving it along `T_world_obj_traj` (T, 4, 4),
    sampled every `dt_s` s, from `q_start_rad` (7,; default home) and back. Infeasible names the
    segment that failed (transit, approach, close, carry, skill, put_down, release, retreat, return).

    `binding_range` (start, stop): the half-open range of samples whose timing is the skill's (a
    pour, a toss). The plan then carries the object freely (re-timed) to sample `start`, runs the
    skill at its own timing (segment `skill`, binding: `too_fast` when it exceeds the limits), and
    puts the object down freely from sample `stop - 1` (segment `put_down`, re-timed). A free
    segment starts and ends at rest, so a skill should start and end slow.

    `riders`: movable objects that travel in or on the carried one (food in a wok). The model
    holds them where they stood, so they are ignored from the grasp on: in the carry (the
    container would collide with its own contents), near the hand and on the way back.
    `tool_contacts`: objects the held object may touch while it is held (a skill's targets:
    the peg under the hammer, the table under the broom); the robot is still kept clear of them."""
    t0 = time.perf_counter()
    if object_name not in model.movable_names:
        raise MotionError(f"plan_manipulation: '{object_name}' is not a movable known object of the model "
                          f"(movable: {list(model.movable_names)})")
    T_obj = np.asarray(T_world_obj_traj, dtype=np.float64)
    if T_obj.ndim != 3 or T_obj.shape[1:] != (4, 4) or len(T_obj) < 1:
        raise MotionError(f"plan_manipulation: T_world_obj_traj must be (T, 4, 4), got {T_obj.shape}")
    if binding_range is not None:
        a, b = (int(v) for v in binding_range)
        if not 0 <= a < b <= len(T_obj) or b - a < 2:
            raise MotionError(f"plan_manipulation: binding_range {binding_range} must hold 2 or more of the "
                              f"{len(T_obj)} samples")
        if settings.carry_binding:
            raise MotionError("plan_manipulation: give either binding_range or carry_binding, not both")
        binding_range = (a, b)
    elif settings.carry_binding:
        binding_range = (0, len(T_obj))
    q_start = model.home_q_arm_rad.copy() if q_start_rad is None else np.asarray(q_start_rad, dtype=np.float64)
    hand_open = model.open_hand_rad if grasp.hand_open_rad is None else grasp.hand_open_rad
    hand_closed = grasp.hand_closed_rad
    tol = settings.tolerances
    timings: dict[str, float] = {}

    riders = frozenset(riders)
    if object_name in riders:
        raise MotionError(f"plan_manipulation: '{object_name}' cannot ride on itself")
    # The carried object may sink `attached_tolerance_m` into what it rests on where it is picked up
    # and put down (pose estimates are millimetres off); from anything else it keeps carried_clearance_m.
    carry_mode = CollisionMode(hand_closed, attached=object_name, T_palm_obj=np.linalg.inv(grasp.T_obj_palm),
                               ignored=riders, carried_may_touch=frozenset(tool_contacts),
                               carried_rests_on=model.resting_on(object_name, T_obj))
    # Approaching, closing and releasing, the hand may touch the object; the arm behind it may not.
    near_mode = CollisionMode(hand_open, ignored=riders, hand_only=frozenset({object_name}))
    closing_mode = CollisionMode(hand_closed, ignored=riders, hand_only=frozenset({object_name}))
    # near the pick, the fingertips may rest on the table top (see the module's docstring)
    tips = model.supports()
    near_tip = replace(near_mode, tip_contact=tips)
    close_tip = replace(closing_mode, tip_contact=tips)
    # releasing and backing out, the object is where the trajectory put it
    released = ((object_name, T_obj[-1]),)
    release_mode, retreat_mode = replace(closing_mode, placed=released), replace(near_mode, placed=released)
    release_hold = replace(release_mode, tip_contact=tips) if settings.tips_at_release else release_mode
    retreat_tip = replace(retreat_mode, tip_contact=tips) if settings.tips_at_release else retreat_mode
    carry_tip = replace(carry_mode, tip_contact=tips)
    # Where the robot stands now, the open hand may already be inside the margin of an object
    # beside it (a bin under the home hand): the transit from there and the return to it may
    # come as close as touching that object, not closer.
    start_mode = CollisionMode(hand_open)
    start_mode = replace(start_mode, hand_near=model.hand_within_margin(q_start, start_mode))
    end_mode = CollisionMode(hand_open, placed=((object_name, T_obj[-1]),), ignored=riders)
    end_mode = replace(end_mode, hand_near=model.hand_within_margin(q_start, end_mode))

    stage = time.perf_counter()
    T_palm = T_obj @ grasp.T_obj_palm
    carry = track_palm_poses(model, T_palm, dt_s, q_start, carry_tip, binding=binding_range or False, tolerances=tol)
    timings["carry_ms"] = _ms(stage)
    if isinstance(carry, Infeasible):
        return carry.in_segment(_held_segment(carry.waypoint, binding_range, len(T_obj)))
    lifted_at = lift_end(model, carry.q_rad, settings.tip_lift_m)
    for k in range(lifted_at, len(carry.q_rad)):
        hit = model.first_collision(carry.q_rad[k], carry_mode)
        if hit is not None:
            return Infeasible(hit.reason, k, _held_segment(k, binding_range, len(T_obj)),
                              "past the lift, the carried hand hits something")
    q_grasp, q_release = carry.q_rad[0], carry.q_rad[-1]

    stage = time.perf_counter()
    approach_path = approach_poses(T_palm[0], settings.approach_distance_m, direction_palm=grasp.approach_palm)
    approach = track_from(model, approach_path[::-1], q_grasp, near_tip, tol)
    if isinstance(approach, Infeasible):
        return approach.in_segment("approach")
    approach_q = approach.q_rad[::-1]
    far = _leading(model, approach_q, T_palm[0][:3, 3], settings.tip_approach_m, within=False)
    for k in range(far):
        hit = model.first_collision(approach_q[k], near_mode)
        if hit is not None:
            return Infeasible(hit.reason, k, "approach", "farther than the approach's last centimetre, the open hand hits something")
    retreat = None
    if settings.release_at_end:
        retreat_path = retreat_poses(T_palm[-1], settings.retreat_distance_m, direction_palm=grasp.approach_palm)
        retreat = track_from(model, retreat_path, q_release, retreat_tip, tol)
        if isinstance(retreat, Infeasible):
            return retreat.in_segment("retreat")
        if retreat_tip is not retreat_mode:
            near = _leading(model, retreat.q_rad, T_palm[-1][:3, 3], settings.tip_approach_m, within=True)
            for k in range(near, len(retreat.q_rad)):
                hit = model.first_collision(retreat.q_rad[k], retreat_mode)
                if hit is not None:
                    return Infeasible(hit.reason, k, "retreat", "past the retreat's first centimetre, the open hand hits something")
    timings["approach_retreat_ms"] = _ms(stage)
    holds = (("close", q_grasp, close_tip),) + ((("release", q_release, release_hold),) if settings.release_at_end else ())
    for kind, q, mode in holds:
        hit = model.first_collision(q, mode)
        if hit is not None:
            return Infeasible(hit.reason, 0, kind, "the closed hand hits something besides the object")

    # Time the tracked segments before the transits are planned: a timed trajectory that leaves
    # the joint limits (toppra's spline overshoots a path that hugs one) rejects the grasp now.
    stage = time.perf_counter()
    rate = settings.control_rate_hz
    slow = settings.approach_limits(model.limits)
    gentle = replace(model.limits, acceleration_rad_s2=model.limits.acceleration_rad_s2 * settings.carry_acceleration_share)
    held: list[tuple[str, TimedTrajectory, np.ndarray, np.ndarray, CollisionMode, str]] = []
    if binding_range is None:
        held.append(("carry", time_free_path(carry.q_rad, gentle, rate), hand_closed, hand_closed, carry_tip, "tracking_ik"))
    else:
        a, b = binding_range
        skill_kind = "carry" if (a, b) == (0, len(T_obj)) else "skill"
        skill = time_binding(carry.t_s[a:b], carry.q_rad[a:b], model.limits, rate)
        if isinstance(skill, Infeasible):
            return replace(skill, waypoint=None if skill.waypoint is None else skill.waypoint + a).in_segment(skill_kind)
        if a > 0:
            held.append(("carry", time_free_path(carry.q_rad[:a + 1], gentle, rate), hand_closed, hand_closed,
                         carry_tip, "tracking_ik"))
        held.append((skill_kind, skill, hand_closed, hand_closed, carry_tip if a == 0 else carry_mode, "tracking_ik"))
        if b < len(T_obj):
            held.append(("put_down", time_free_path(carry.q_rad[b - 1:], gentle, rate), hand_closed, hand_closed,
                         carry_mode, "tracking_ik"))
    middle: list[tuple[str, TimedTrajectory, np.ndarray, np.ndarray, CollisionMode, str]] = [
        ("approach", time_free_path(approach_q, slow, rate), hand_open, hand_open, near_tip, "tracking_ik"),
        ("close", hold_at(q_grasp, settings.hand_ramp_s(hand_open, hand_closed, settings.close_duration_s), rate),
         hand_open, hand_closed, close_tip, "hold"),
        *held,
    ]
    if retreat is not None:
        middle += [
            ("release", hold_at(q_release, settings.hand_ramp_s(hand_closed, hand_open, settings.release_duration_s), rate),
             hand_closed, hand_open, release_hold, "hold"),
            ("retreat", time_free_path(retreat.q_rad, slow, rate), hand_open, hand_open, retreat_tip, "tracking_ik"),
        ]
    for kind, timed, _, _, _, _ in middle:
        bad = _first_limit_violation(model, timed.q_rad)
        if bad is not None:
            return Infeasible("joint_limit", bad[0], kind, f"the timed trajectory leaves joint{bad[1] + 1}'s range")
    timings["timing_ms"] = _ms(stage)

    stage = time.perf_counter()
    transit = timed_transit(model, q_start, approach_q[0], start_mode, settings, seed)
    if isinstance(transit, Infeasible):
        return transit.in_segment("transit")
    back = None
    if settings.return_to_start and retreat is not None:
        back = timed_transit(model, retreat.q_rad[-1], q_start, end_mode, settings, seed)
        if isinstance(back, Infeasible):
            return back.in_segment("return")
    timings["transit_ms"] = _ms(stage)

    pieces: list[tuple[str, TimedTrajectory, np.ndarray, np.ndarray, CollisionMode, str]] = [
        ("transit", transit[0], hand_open, hand_open, start_mode, transit[1]),
        *middle,
    ]
    if back is not None:
        pieces.append(("return", back[0], hand_open, hand_open, end_mode, back[1]))

    # Each segment starts where the one before it ends: a jump between them (another IK branch for
    # the same palm pose) is a command the servos cannot follow.
    for (kind_before, before, *_), (kind_after, after, *_) in zip(pieces[:-1], pieces[1:]):
        jump = float(np.max(np.abs(after.q_rad[0] - before.q_rad[-1])))
        if jump > JOIN_TOLERANCE_RAD:
            return Infeasible("singular", 0, kind_after, f"starts {jump:.3f} rad from where the {kind_before} ends")

    stage = time.perf_counter()
    for kind, timed, _, _, mode, _ in middle:  # the transits were re-checked by `timed_transit`
        q = timed.q_rad
        if mode is near_tip:  # the approach: strict until its last stretch, where the fingertips may touch
            cut = _leading(model, q, T_palm[0][:3, 3], settings.tip_approach_m, within=False)
            parts = ((near_mode, 0, q[:cut]), (near_tip, max(cut - 1, 0), q[max(cut - 1, 0):]))
        elif mode is retreat_tip and retreat_tip is not retreat_mode:  # its first stretch as the release, strict after
            cut = _leading(model, q, T_palm[-1][:3, 3], settings.tip_approach_m, within=True)
            parts = ((retreat_tip, 0, q[:cut + 1]), (retreat_mode, cut, q[cut:]))
        elif mode is carry_tip:  # the carry: the fingertips may touch while it lifts, strict after
            cut = lift_end(model, q, settings.tip_lift_m)
            parts = ((carry_tip, 0, q[:cut + 1]), (carry_mode, cut, q[cut:]))
        else:
            parts = ((mode, 0, q),)
        for md, off, part in parts:
            if len(part) == 0:
                continue
            bad = check_path_densely(model, part, md, settings.dense_step_rad)
            if bad is not None:
                return Infeasible(bad.reason, None if bad.waypoint is None else bad.waypoint + off, kind,
                                  "the timed trajectory failed the dense re-check")
    timings["recheck_ms"] = _ms(stage)

    segments = []
    t_offset = 0.0
    for kind, timed, h0, h1, _, planner in pieces:
        segments.append(Segment(
            kind, timed.t_s + t_offset, timed.q_rad, timed.qd_rad_s, np.asarray(h0), np.asarray(h1),
            binding=timed.binding, planner=planner,
        ))
        t_offset += timed.duration_s
    timings["total_ms"] = _ms(t0)
    timings["carry_waypoints"] = float(len(T_obj))
    timings["carry_max_position_error_m"] = float(carry.position_error_m.max())
    timings["carry_max_orientation_error_rad"] = float(carry.orientation_error_rad.max())
    return MotionPlan(tuple(segments), grasp, object_name, timings)


def lift_end(model: PlanningModel, q_rad: np.ndarray, height_m: float) -> int:
    """Index of the first configuration of a carry (or a lift) whose palm is more than `height_m` above the
    palm at its first one (len(q_rad) when none is): where the fingertips' lift from the table ends."""
    z0 = model.T_world_palm(q_rad[0])[2, 3]
    for k in range(1, len(q_rad)):
        if model.T_world_palm(q_rad[k])[2, 3] - z0 > height_m:
            return k
    return len(q_rad)


def _leading(model: PlanningModel, q_rad: np.ndarray, p_world: np.ndarray, distance_m: float, within: bool) -> int:
    """The number of leading configurations whose palm lies within `distance_m` of `p_world`
    (`within`; a retreat's first stretch from the release) or farther from it (an approach's
    stretch before its last, ending at the grasp)."""
    for k in range(len(q_rad)):
        if (np.linalg.norm(model.T_world_palm(q_rad[k])[:3, 3] - p_world) <= distance_m) != within:
            return k
    return len(q_rad)


def _first_limit_violation(model: PlanningModel, q_rad: np.ndarray) -> tuple[int, int] | None:
    """(sample, joint) of the first sample outside the joint ranges, or None (vectorised)."""
    lo, hi = model.limits.lower_rad - 1e-6, model.limits.upper_rad + 1e-6
    out = (q_rad < lo) | (q_rad > hi)
    if not out.any():
        return None
    k, j = np.argwhere(out)[0]
    return int(k), int(j)


def _held_segment(k: int | None, binding_range: tuple[int, int] | None, n: int) -> str:
    """The held segment a carry waypoint belongs to: carry, skill or put_down."""
    if binding_range is None or binding_range == (0, n) or k is None:
        return "carry"
    a, b = binding_range
    return "carry" if k < a else ("skill" if k < b else "put_down")


def track_from(
    model: PlanningModel, T_world_palm: np.ndarray, q_seed: np.ndarray, mode: CollisionMode, tol: TrackingTolerances
) -> JointTrajectory | Infeasible:
    """Track poses whose first one is already reached at `q_seed`, from `q_seed` itself (no cold
    start, no early rejection, no other branch): the segment joins the one that ends there."""
    return track_palm_poses(model, T_world_palm, 1.0, q_seed, mode, tolerances=tol, start_at_seed=True)


TRANSIT_REPLANS = 2
"""Transits planned again (each with another seed) when the timed one fails the dense re-check."""


def timed_transit(model: PlanningModel, q_from: np.ndarray, q_to: np.ndarray, mode: CollisionMode,
                  settings: ManipulationSettings, seed: int) -> tuple[TimedTrajectory, str] | Infeasible:
    """A transit from `q_from` to `q_to` (7,) under `mode`, timed (toppra, held at the joint
    limits) and re-checked densely, with its planner's name; or the Infeasible of the last try.

    The planner's path passes its own dense check, but the timed trajectory follows a spline
    through it that may cut a corner into an obstacle it passed within the margin (seen on
    cluttered_precise_pick_place: a thumb against a distractor); such a transit is planned again
    with another seed, up to `TRANSIT_REPLANS` times, instead of rejecting the grasp. Which path a
    planner finds depends on its wall-time budgets, so the retry also keeps a grasp from failing on
    the machine's load."""
    last: Infeasible | None = None
    for attempt in range(TRANSIT_REPLANS + 1):
        found = plan_transit(model, q_from, q_to, mode, settings.transit, seed + 7919 * attempt)
        if isinstance(found, Infeasible):
            return found if last is None else last
        timed = time_free_path(found.q_rad, model.limits, settings.control_rate_hz, clip_to_limits=True)
        bad = check_path_densely(model, timed.q_rad, mode, settings.dense_step_rad)
        if bad is None:
            return timed, found.planner
        last = replace(bad, detail=f"the timed trajectory failed the dense re-check "
                                   f"({attempt + 1} transit{'s' if attempt else ''} planned)")
        if found.planner == "straight":
            break  # the straight line comes out the same every time
    return last


def hold_at(q: np.ndarray, duration_s: float, rate_hz: float) -> TimedTrajectory:
    """The arm held at `q` (7,) for `duration_s` (at least one control period), sampled at `rate_hz`."""
    n = max(2, int(round(duration_s * rate_hz)) + 1)
    t = np.linspace(0.0, max(duration_s, 1.0 / rate_hz), n)
    return TimedTrajectory(t, np.repeat(q[None], n, axis=0), np.zeros((n, 7)))


def _ms(since: float) -> float:
    return (time.perf_counter() - since) * 1000.0
