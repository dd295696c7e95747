"""Close each finger until it touches the object (kinematically, in MuJoCo, the object held still).

Each finger's DoF is swept from its pregrasp value towards its upper limit in coarse steps; the first
step whose links reach the object is refined by bisection, and the finger stops at the last
collision-free angle (within `ClosingSettings.resolution_rad`). A finger that never touches ends
fully closed. The four fingers close first, then the thumb bend; the thumb rotation stays at its
pregrasp value.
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


def close_fingers(scene: GraspScene, T_obj_palm: np.ndarray, q_pregrasp_rad: np.ndarray,
                  settings: ClosingSettings = ClosingSettings(), support: SupportPlane | None = None) -> ClosingResult:
    """Close the fingers of the hand at `T_obj_palm` from `q_pregrasp_rad` until contact. With a
    `support` (the table), a finger also stops where the hand would come closer to the support than
    its clearance, as it stops on a table top: it is blocked there, not touching."""
    lim = command_limits_rad()
    q = np.array(q_pregrasp_rad, dtype=np.float64)
    scene.set_grasp(T_obj_palm, q)
    touched = []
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
            if support is not None and not support.clears(scene.lowest_hand_height_m(support)):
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
                if support.clears(scene.lowest_hand_height_m(support)) and scene.finger_distance(finger, distmax=0.01) > 0.0:
                    free = mid
                else:
                    blocked = mid
            q[k] = free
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
    return ClosingResult(q, squeeze, tuple(touched), evals)
