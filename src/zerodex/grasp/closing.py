"""Close each finger until it touches the object (kinematically, in MuJoCo, the object held still).

Each finger's DoF is swept from its pregrasp value towards its upper limit in coarse steps; the first
step whose links reach the object is refined by bisection, and the finger stops at the last
collision-free angle (within `ClosingSettings.resolution_rad`). A finger that never touches ends
fully closed. The four fingers close first, then the thumb bend; the thumb rotation stays at its
pregrasp value.

With a support (the table), a finger that reaches it before the object stops there, on the table
top (`ClosingResult.blocked`). Where the support lets the fingertips touch it
(`SupportPlane.with_tip_contact`), `close_with_lift` closes the way a hand picks something flat off a
table: a fingertip that meets the table top before the object slides along it, which lifts the
hand; quasi-statically, the palm is raised along the support's normal by what the blocked
fingertip still lacks to reach the object at the table's height, and the fingers close again from
the pregrasp, until the thumb and two fingers touch or nothing more is gained.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.grasp.hand_model import command_limits_rad
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.support import SupportPlane
from zerodex.robot import HAND_DOF_NAMES

CLOSING_ORDER: tuple[tuple[str, str], ...] = (
    ("index", "index"), ("middle", "middle"), ("ring", "ring"), ("little", "little"), ("thumb", "thumb_bend"),
)
"""(finger, DoF) in the order they close."""


@dataclass(frozen=True)
class ClosingSettings:
    """coarse_steps: sweep steps over a DoF's range; bisections: refinement steps after the first
    touching step; squeeze_margin_rad: added to each DoF that touched (fingers, thumb bend) for the
    squeeze command (with kp 5 N m/rad that is 0.75 N m, about 7.5 N at a fingertip, while the finger
    stays at contact). squeeze_to_limit: instead, command each DoF that touched to its upper limit, so
    the servo presses with its torque limit (1 N m, about 10 N at a fingertip; the thumb bend 1.5 N m)."""

    coarse_steps: int = 8
    bisections: int = 6
    squeeze_margin_rad: tuple[float, ...] = (0.15, 0.15, 0.15, 0.15, 0.1, 0.0)
    squeeze_to_limit: bool = False

    @property
    def resolution_rad(self) -> float:
        span = float(np.max(np.diff(command_limits_rad(), axis=1)))
        return span / self.coarse_steps / 2 ** self.bisections


@dataclass(frozen=True)
class ClosingResult:
    """q_grasp_rad: fingers at first contact; q_squeeze_rad: with the margin; touched: fingers that
    reached the object; evaluations: kinematic checks used."""

    q_grasp_rad: np.ndarray
    q_squeeze_rad: np.ndarray
    touched: tuple[str, ...]
    evaluations: int
    blocked: tuple[str, ...] = ()
    """Fingers stopped by the support before they reached the object."""


def close_fingers(scene: GraspScene, T_obj_palm: np.ndarray, q_pregrasp_rad: np.ndarray,
                  settings: ClosingSettings = ClosingSettings(), support: SupportPlane | None = None) -> ClosingResult:
    """Close the fingers of the hand at `T_obj_palm` from `q_pregrasp_rad` until contact. With a
    `support` (the table), a finger also stops where the hand would come closer to the support than
    its clearance, as it stops on a table top: it is blocked there, not touching."""
    lim = command_limits_rad()
    q = np.array(q_pregrasp_rad, dtype=np.float64)
    scene.set_grasp(T_obj_palm, q)
    touched = []
    blocked_by_support = []
    evals = 0
    for finger, dof in CLOSING_ORDER:
        k = HAND_DOF_NAMES.index(dof)
        grid = np.linspace(q[k], lim[k, 1], settings.coarse_steps + 1)[1:]
        free = q[k]
        hit = None
        blocked = None
        for value in grid:
            q[k] = value
            scene.set_fingers(q)
            evals += 1
            if support is not None and not scene.hand_clears(support):
                blocked = value
                break
            if scene.finger_distance(finger, distmax=0.01) <= 0.0:
                hit = value
                break
            free = value
        if blocked is not None:  # on the table top: the finger stays where it is last clear of it
            for _ in range(settings.bisections):
                mid = 0.5 * (free + blocked)
                q[k] = mid
                scene.set_fingers(q)
                evals += 1
                if scene.hand_clears(support) and scene.finger_distance(finger, distmax=0.01) > 0.0:
                    free = mid
                else:
                    blocked = mid
            q[k] = free
            scene.set_fingers(q)
            if scene.finger_distance(finger, distmax=0.01) <= TOUCH_AT_BLOCK_M:
                touched.append(finger)  # on the table top and at the object at once
            else:
                blocked_by_support.append(finger)
            continue
        if hit is None:
            q[k] = lim[k, 1]
            continue
        for _ in range(settings.bisections):
            mid = 0.5 * (free + hit)
            q[k] = mid
            scene.set_fingers(q)
            evals += 1
            if scene.finger_distance(finger, distmax=0.01) <= 0.0:
                hit = mid
            else:
                free = mid
        q[k] = free
        touched.append(finger)
    scene.set_fingers(q)
    margin = np.array(settings.squeeze_margin_rad)
    touching_dofs = np.array([HAND_DOF_NAMES.index(dof) for f, dof in CLOSING_ORDER if f in touched], dtype=int)
    squeeze = q.copy()
    if settings.squeeze_to_limit:
        squeeze[touching_dofs] = lim[touching_dofs, 1]
    else:
        squeeze[touching_dofs] += margin[touching_dofs]
    squeeze = np.clip(squeeze, lim[:, 0], lim[:, 1])
    return ClosingResult(q, squeeze, tuple(touched), evals, tuple(blocked_by_support))


TOUCH_AT_BLOCK_M = 0.001
"""A finger stopped by the support this close to the object (m) touches it as well."""


@dataclass(frozen=True)
class LiftSettings:
    """`close_with_lift`: at most `max_lift_m` of palm lift in at most `iterations` re-closings; each
    lift is what the blocked fingertip lacks plus `margin_m`, and at least `min_step_m`."""

    max_lift_m: float = 0.03
    iterations: int = 4
    margin_m: float = 0.0005
    min_step_m: float = 0.001


@dataclass(frozen=True)
class LiftedClosing:
    """What `close_with_lift` found: the palm pose it ended at (`T_obj_palm`, lifted by `lift_m` along
    the support's normal) and the closing there."""

    T_obj_palm: np.ndarray
    closing: ClosingResult
    lift_m: float


def close_with_lift(scene: GraspScene, T_obj_palm: np.ndarray, q_pregrasp_rad: np.ndarray, support: SupportPlane,
                    settings: ClosingSettings = ClosingSettings(), lift: LiftSettings = LiftSettings(),
                    min_fingers: int = 2) -> LiftedClosing | None:
    """Close the fingers at `T_obj_palm` onto the object and the `support` (normally one in tip
    contact); where a finger is stopped by the support before the object and the thumb with
    `min_fingers` others do not touch yet, raise the palm along the support's normal by what that
    fingertip lacks (the depth it would reach under the table top when closed on to the object, less
    the tip depth allowed) and close again. Returns the best closing seen (most fingers touching,
    the thumb counting first; the lower palm on ties), or None when even the pregrasp breaks the support's rule."""
    T0 = np.asarray(T_obj_palm, dtype=np.float64)
    up = support.normal_obj
    best: tuple[tuple[int, int], LiftedClosing] | None = None
    h = 0.0
    for _ in range(lift.iterations):
        T = T0.copy()
        T[:3, 3] += h * up
        scene.set_grasp(T, q_pregrasp_rad)
        if not scene.hand_clears(support):
            return best[1] if best is not None else None
        closed = close_fingers(scene, T, q_pregrasp_rad, settings, support)
        key = ("thumb" in closed.touched, sum(f != "thumb" for f in closed.touched))
        if best is None or key > best[0]:
            best = (key, LiftedClosing(T, closed, h))
        if key[0] and key[1] >= min_fingers or not closed.blocked:
            break
        need = _lift_needed(scene, T, closed, support)
        if need is None:
            break
        h += max(need + lift.margin_m, lift.min_step_m)
        if h > lift.max_lift_m:
            break
    return best[1]


def _lift_needed(scene: GraspScene, T_obj_palm: np.ndarray, closed: ClosingResult,
                 support: SupportPlane) -> float | None:
    """The most any blocked finger lacks (m) to reach the object: each is closed on past the support
    (the others as they are) until it touches the object; how far its links then sink below the
    support's allowed depth. None when no blocked finger reaches the object even fully closed."""
    lim = command_limits_rad()
    dof = {f: d for f, d in CLOSING_ORDER}
    worst = None
    for finger in closed.blocked:
        k = HAND_DOF_NAMES.index(dof[finger])
        q = closed.q_grasp_rad.copy()
        scene.set_grasp(T_obj_palm, q)
        found = False
        for value in np.linspace(q[k], lim[k, 1], 13)[1:]:
            q[k] = value
            scene.set_fingers(q)
            if scene.finger_distance(finger, distmax=0.01) <= 0.0:
                found = True
                break
        if not found:
            continue
        lack = support.shortfall_m(*scene.lowest_heights_m(support))
        worst = lack if worst is None else max(worst, lack)
    return worst


def limit_squeeze_on_support(scene: GraspScene, T_obj_palm: np.ndarray, q_grasp_rad: np.ndarray,
                             q_squeeze_rad: np.ndarray, support: SupportPlane, bisections: int = 5) -> np.ndarray:
    """The squeeze command with each DoF's margin cut back (by bisection) where, the other DoFs at the
    grasp, that DoF's squeeze alone would take the hand past the `support`'s rule: kinematically a
    squeezed fingertip moves on into what it presses, and one resting on the table top would sink
    into it (the planner allows a fingertip 2 mm into the table, no more). The servo's grip then
    comes from the margin left (kp x margin)."""
    q_grasp = np.asarray(q_grasp_rad, dtype=np.float64)
    out = q_grasp.copy()
    scene.set_grasp(T_obj_palm, q_grasp)
    for k in range(len(q_grasp)):
        target = float(q_squeeze_rad[k])
        if target == q_grasp[k]:
            continue
        q = q_grasp.copy()
        q[k] = target
        scene.set_fingers(q)
        if scene.hand_clears(support):
            out[k] = target
            continue
        lo, hi = q_grasp[k], target
        for _ in range(bisections):
            q[k] = 0.5 * (lo + hi)
            scene.set_fingers(q)
            if scene.hand_clears(support):
                lo = q[k]
            else:
                hi = q[k]
        out[k] = lo
    scene.set_fingers(q_grasp)
    return out
