"""The tool-use object trajectory: lift the tool from where it lies, carry it (free) to the aligned
skill's first pose, the skill itself (its timing bound), then put it back down where it lay (free)
and let go, or end holding it at the skill's last pose.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from zerodex.actions.action import AtomicAction
from zerodex.actions.alignment import AlignedAction, Reach, align_action
from zerodex.actions.errors import ActionError
from zerodex.actions.trajectory import ObjectTrajectory
from zerodex.actions.transfer import LIFT_CLEARANCE_M, TRANSFER_SPEED_M_S
from zerodex.geometry.se3 import interpolate, rotation_angle_rad
from zerodex.known_objects import KnownObject

#: Turning rate of the free phases (rad/s): the orientation change is spread over enough samples.
CARRY_TURN_RAD_S = 1.0
#: Height above its resting pose at which the tool is let go when put down (m).
PUT_DOWN_HEIGHT_M = 0.01
#: A skill's first pose this close to the tool's present one (m, rad) is reached directly.
NEAR_M, NEAR_RAD = 0.01, 0.05
#: A skill that starts straight above (or below) the tool's present pose, within this horizontal
#: distance (m) and this turn (rad), is reached by one straight vertical move (a wok lifted off its
#: burner to where the toss starts), not by the travel-height detour.
STRAIGHT_XY_M, STRAIGHT_RAD = 0.03, 0.35


def tool_use_trajectory(
    action: AtomicAction,
    X_app_world: np.ndarray,
    X_term_world: np.ndarray | None,
    tool: KnownObject,
    obstacles: Sequence[KnownObject] = (),
    *,
    put_down: bool = True,
    speed_m_s: float = TRANSFER_SPEED_M_S,
    turn_rad_s: float = CARRY_TURN_RAD_S,
    aligned: AlignedAction | None = None,
    reach: Reach | None = None,
) -> ObjectTrajectory:
    """The tool's poses (at the action's rate) for one tool-use step.

    Phases: lift (straight up from `tool.T_world_obj`), carry (at a travel height clearing
    every obstacle's top by LIFT_CLEARANCE_M, turning to the skill's first orientation), lower
    (straight down to the skill's first pose), skill (the aligned action: `binding_range`), and with
    `put_down`: put_down (up, across and down to the tool's original pose, PUT_DOWN_HEIGHT_M above
    it, released). Without `put_down` the trajectory ends at the skill's last pose, still held.
    `aligned`: an alignment already made (else `align_action` on the points and the tool's pose,
    with `reach` choosing a free heading).
    """
    if not (speed_m_s > 0 and turn_rad_s > 0):
        raise ActionError(f"tool use: speed_m_s and turn_rad_s must be positive, got {speed_m_s}, {turn_rad_s}")
    if aligned is None:
        aligned = align_action(action, X_app_world, X_term_world, tool.T_world_obj, reach)
    dt = aligned.dt_s
    skill = aligned.T_world_obj
    T_now = tool.T_world_obj
    tops = [float(o.mesh_world().vertices[:, 2].max()) for o in obstacles if o.name != tool.name]
    top = max(tops + [float(tool.mesh_world().vertices[:, 2].min())])  # the tool's own top is no obstacle to it
    segments: list[tuple[str, np.ndarray]] = []
    segments += _approach(T_now, skill[0], tool, top, dt, speed_m_s, turn_rad_s, ("lift", "carry", "lower"))
    segments.append(("skill", skill))
    if put_down:
        T_rest = T_now.copy()
        T_rest[2, 3] += PUT_DOWN_HEIGHT_M
        back = _approach(skill[-1], T_rest, tool, top, dt, speed_m_s, turn_rad_s, ("put_down",) * 3)
        merged = np.concatenate([s for _, s in back]) if back else T_rest[None]
        segments.append(("put_down", merged))
    # samples: T_now, then each segment's samples (each segment excludes its start pose)
    poses = [T_now[None]]
    names = ["start"]
    for name, seg in segments:
        if name == "skill":
            if not np.allclose(poses[-1][-1], seg[0], atol=1e-9):
                raise ActionError("tool use: the approach does not end at the skill's first pose")
            names[-1] = "skill"  # the skill's first pose is the approach's last sample
            seg = seg[1:]
        poses.append(seg)
        names += [name] * len(seg)
    if names[0] == "start":
        names[0] = names[1] if len(names) > 1 else "skill"
    T = np.concatenate(poses)
    fixed: list[tuple[str, int, int]] = []
    for i, name in enumerate(names):
        if fixed and fixed[-1][0] == name:
            fixed[-1] = (name, fixed[-1][1], i + 1)
        else:
            fixed.append((name, i, i + 1))
    binding = next((a, b) for name, a, b in fixed if name == "skill")
    notes = list(aligned.notes)
    return ObjectTrajectory(
        T_world_obj=T,
        dt_s=dt,
        binding_range=binding,
        kind=action.category,
        release_at_end=put_down,
        phases=tuple(fixed),
        action=action.name,
        length_mismatch_m=aligned.length_mismatch_m,
        end_error_m=aligned.end_error_m,
        notes=tuple(notes),
    )


def _approach(T_from: np.ndarray, T_to: np.ndarray, tool: KnownObject, top_z: float, dt: float, speed: float,
              turn: float, names: tuple[str, str, str]) -> list[tuple[str, np.ndarray]]:
    """Samples after `T_from` up to and including `T_to`: up, across turning, down (or directly
    when the two poses are near, or straight up / down when one lies above the other)."""
    dist = float(np.linalg.norm(T_to[:3, 3] - T_from[:3, 3]))
    if dist < NEAR_M and rotation_angle_rad(T_from, T_to) < NEAR_RAD:
        return [(names[1], _segment(T_from, T_to, dt, speed, turn))] if dist > 0 or rotation_angle_rad(T_from, T_to) > 0 else []
    xy = float(np.linalg.norm(T_to[:2, 3] - T_from[:2, 3]))
    if xy < STRAIGHT_XY_M and rotation_angle_rad(T_from, T_to) < STRAIGHT_RAD:
        name = names[0] if T_to[2, 3] >= T_from[2, 3] else names[2]
        return [(name, _segment(T_from, T_to, dt, speed, turn))]
    mesh = tool.mesh_obj
    below = max(_below_origin(mesh, T_from), _below_origin(mesh, T_to))
    z_travel = max(top_z + LIFT_CLEARANCE_M + below, T_from[2, 3] + LIFT_CLEARANCE_M, T_to[2, 3])
    up = T_from.copy()
    up[2, 3] = max(z_travel, T_from[2, 3])
    over = T_to.copy()
    over[2, 3] = max(z_travel, T_to[2, 3])
    out = []
    for name, a, b in zip(names, (T_from, up, over), (up, over, T_to)):
        seg = _segment(a, b, dt, speed, turn)
        if len(seg):
            out.append((name, seg))
    return out


def _segment(A: np.ndarray, B: np.ndarray, dt: float, speed: float, turn: float) -> np.ndarray:
    """Poses from A (excluded) to B (included), spaced by at most speed*dt and turn*dt."""
    dist = float(np.linalg.norm(B[:3, 3] - A[:3, 3]))
    ang = rotation_angle_rad(A, B)
    if dist < 1e-12 and ang < 1e-12:
        return np.zeros((0, 4, 4))
    n = max(1, int(math.ceil(dist / (speed * dt))), int(math.ceil(ang / (turn * dt))))
    return interpolate(A, B, np.arange(1, n + 1) / n)




def _below_origin(mesh, T: np.ndarray) -> float:
    """How far the mesh's lowest point lies below the frame origin in pose T."""
    z = np.asarray(mesh.vertices) @ T[:3, :3].T[:, 2]
    return float(-z.min())


