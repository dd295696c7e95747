"""Back out of where an interrupted execution left the robot: open the hand, lift it, go home.

An execution that stops part-way (a grasp lost in a drag, a collision) leaves the arm where it
was, the hand often on the object and its fingertips on the table. Every later plan would start
there: its transit from a configuration in contact is refused ("the start configuration
collides"; throw_away_trash tuning seed 113, 14 of 24 edge pinches), and a plan that does start
returns there. `plan_recovery` plans, from the robot's state and a planning model of the scene as
estimated now, a release (the hand opened where it stands, not checked: it is there already), a
retreat (the palm straight up by `lift_m`, orientation kept; fingertips on the supports and the
hand in the object allowed until the palm has risen `ManipulationSettings.tip_lift_m`, strict
after), and a return (a transit to the home configuration). Its result is a `MotionPlan` like any other, executed by `Env.execute`.

    plan = plan_recovery(model, state.q_arm_rad, state.hand_rad, near="trash")
    if not isinstance(plan, Infeasible):
        env.execute(plan.robot_trajectory())
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from zerodex.motion.approach import APPROACH_STEP_M
from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.manipulation import ManipulationSettings, hold_at, lift_end, track_from
from zerodex.motion.plan import GraspCandidate, MotionPlan, Segment
from zerodex.motion.robot_model import CollisionMode, PlanningModel
from zerodex.motion.timing import time_free_path
from zerodex.motion.transit import check_path_densely, plan_transit

#: How far (m) the palm rises straight up before the transit home.
RECOVERY_LIFT_M = 0.08


def plan_recovery(model: PlanningModel, q_arm_rad: np.ndarray, hand_rad: np.ndarray, near: str | None = None,
                  lift_m: float = RECOVERY_LIFT_M, settings: ManipulationSettings = ManipulationSettings(),
                  seed: int = 0) -> MotionPlan | Infeasible:
    """Release, lift `lift_m` and return home from the arm at `q_arm_rad` (7,) with the hand at
    `hand_rad` (6,). near: a movable object of the model the hand may be touching or in (the one
    the interrupted plan was at). Infeasible names the segment (release, retreat, return)."""
    q0 = np.asarray(q_arm_rad, dtype=np.float64)
    hand0 = np.asarray(hand_rad, dtype=np.float64)
    if q0.shape != (7,) or hand0.shape != (6,) or not (np.all(np.isfinite(q0)) and np.all(np.isfinite(hand0))):
        raise MotionError(f"plan_recovery: q_arm_rad (7,) and hand_rad (6,) finite needed, got {q0.shape}, {hand0.shape}")
    if not (np.isfinite(lift_m) and lift_m > 0):
        raise MotionError(f"plan_recovery: lift_m must be positive, got {lift_m}")
    if near is not None and near not in model.movable_names:
        raise MotionError(f"plan_recovery: '{near}' is not a movable known object of the model "
                          f"(movable: {list(model.movable_names)})")
    hand_open = model.open_hand_rad
    touching = frozenset({near}) if near is not None else frozenset()
    tips = model.supports()
    lift_tip = CollisionMode(hand_open, hand_only=touching, tip_contact=tips)
    strict = CollisionMode(hand_open)
    rate = settings.control_rate_hz

    T0 = model.T_world_palm(q0)
    n = max(2, int(np.ceil(lift_m / APPROACH_STEP_M)) + 1)
    poses = np.repeat(T0[None], n, axis=0)
    poses[:, 2, 3] += np.linspace(0.0, lift_m, n)
    lift = track_from(model, poses, q0, lift_tip, settings.tolerances)
    if isinstance(lift, Infeasible):
        return lift.in_segment("retreat")
    cut = lift_end(model, lift.q_rad, settings.tip_lift_m)
    for k in range(cut, len(lift.q_rad)):
        hit = model.first_collision(lift.q_rad[k], strict)
        if hit is not None:
            return Infeasible(hit.reason, k, "retreat", "past the lift's first centimetres, the open hand hits something")
    up = time_free_path(lift.q_rad, settings.approach_limits(model.limits), rate, clip_to_limits=True)
    start_mode = replace(strict, hand_near=model.hand_within_margin(up.q_rad[-1], strict))
    home = plan_transit(model, up.q_rad[-1], model.home_q_arm_rad, start_mode, settings.transit, seed)
    if isinstance(home, Infeasible):
        return home.in_segment("return")
    back = time_free_path(home.q_rad, model.limits, rate, clip_to_limits=True)
    release = hold_at(q0, settings.hand_ramp_s(hand0, hand_open, settings.release_duration_s), rate)
    cut = lift_end(model, up.q_rad, settings.tip_lift_m)  # on the timed samples
    for kind, mode, off, q in (("retreat", lift_tip, 0, up.q_rad[:cut + 1]), ("retreat", strict, cut, up.q_rad[cut:]),
                               ("return", start_mode, 0, back.q_rad)):
        bad = check_path_densely(model, q, mode, settings.dense_step_rad) if len(q) else None
        if bad is not None:
            return Infeasible(bad.reason, None if bad.waypoint is None else bad.waypoint + off, kind,
                              "the timed trajectory failed the dense re-check")
    segments, t = [], 0.0
    for kind, timed, h0, planner in (("release", release, hand0, "hold"), ("retreat", up, hand_open, "tracking_ik"),
                                     ("return", back, hand_open, home.planner)):
        segments.append(Segment(kind, timed.t_s + t, timed.q_rad, timed.qd_rad_s, h0, hand_open, planner=planner))
        t += timed.duration_s
    label = GraspCandidate(np.eye(4), 0.0, hand0, hand_open, label="recovery")
    return MotionPlan(tuple(segments), label, near or "", {"lift_m": float(lift_m)})
