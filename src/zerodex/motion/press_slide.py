"""Sliding a flat object along the table under the fingertips (a press and a drag).

A slab a few millimetres thick (a snack wrapper) leaves no room for a fingertip under it, and a
pinch of its upper edges pushes it out of the hand (docs/grasp.md). What the hand can do is press
it and drag it: the palm over it, pitched `PRESS_PITCH_DEG` so that the wrist stays clear of the
table, the ring, middle and index fingertips on its top, each finger commanded `PRESS_DEPTH_M`
past the top so that its servo stalls pressing; the object then follows the hand while the
fingertips' friction on it exceeds the table's under it (MuJoCo combines friction by the larger
coefficient: hand 1.0 on a 0.6 wrapper, 0.8 table under it, so about four times the object's
weight of press is enough). The press is a `GraspCandidate` and the drag an object trajectory, so
`plan_manipulation` plans it like a carry and `SimEnv.execute` holds it like one (the pressing
drives are its holding check).

    candidate = press_candidate(HandModel.load(), wrapper, fingers_world=(1, 0))
    T_traj = slide_trajectory(wrapper.T_world_obj, direction_world=(0, -1), distance_m=0.12)
    plan = plan_manipulation(model, "trash", candidate, T_traj, SLIDE_DT_S,
                             settings=ManipulationSettings(tips_at_release=True))

`tips_at_release`: the release and the retreat's first centimetre may have the fingertips on the
table, as the pick's close and approach may; without it the planner refuses to let go of a press.
Sliding a wrapper over the table's edge and pinching the overhang is what this is for
(docs/motion.md).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from zerodex.geometry.se3 import rotation_about
from zerodex.known_objects import KnownObject
from zerodex.motion.errors import MotionError
from zerodex.motion.plan import GraspCandidate

#: The palm's pitch from palm-down (deg): the fingers point down the slope, the wrist above them.
#: Palm-down and level, the wrist lies 4 cm over the table and meets what stands behind the object
#: or is out of the arm's reach (throw_away_trash seed 1).
PRESS_PITCH_DEG = 30.0
#: How far (m) the palm is lowered after the lowest fingertip of the half-closed hand is put on
#: the object's top: deeper fingertips reach their press before their arc turns back up.
PRESS_LOWER_M = 0.007
#: How far past the object's top (m) each pressing finger is commanded: the servo stalls there and
#: presses (3 to 4 N a finger in the simulated hand). At most the object's thickness less
#: `PRESS_TABLE_MARGIN_M`: the distal phalanx reaches below its tip point, and the planner lets it
#: sink 2 mm into the table, no more.
PRESS_DEPTH_M = 0.005
PRESS_TABLE_MARGIN_M = 0.003
PRESS_MIN_DEPTH_M = 0.001
#: The pregrasp: each finger this far (rad) short of touching the top.
PRESS_OPEN_MARGIN_RAD = 0.25
#: Mean speed (m/s) and sample interval (s) of the drag.
SLIDE_SPEED_M_S = 0.05
SLIDE_DT_S = 0.02
#: Fingers that press (RH56 command order: little, ring, middle, index); at least this many must
#: reach the top.
PRESS_FINGERS = (0, 1, 2, 3)
MIN_PRESSING_FINGERS = 2


def press_candidate(hand, obj: KnownObject, fingers_world: Sequence[float] = (1.0, 0.0),
                    pitch_deg: float = PRESS_PITCH_DEG, lower_m: float = PRESS_LOWER_M,
                    depth_m: float = PRESS_DEPTH_M, label: str = "press") -> GraspCandidate:
    """The press on `obj`'s top as a grasp: the palm over the top's centre, its fingers along the
    horizontal `fingers_world` (x, y), pitched `pitch_deg` down; per finger the command that
    brings its tip `depth_m` under the top (at most the object's thickness less
    `PRESS_TABLE_MARGIN_M`, at least `PRESS_MIN_DEPTH_M`), and
    `PRESS_OPEN_MARGIN_RAD` short of touching it as the pregrasp. `hand`: a `grasp.HandModel`."""
    if not 0.0 <= pitch_deg < 90.0:
        raise MotionError(f"press_candidate: pitch_deg must be in [0, 90), got {pitch_deg}")
    if lower_m < 0 or depth_m <= 0:
        raise MotionError(f"press_candidate: lower_m must be >= 0 and depth_m > 0, got {lower_m}, {depth_m}")
    fx = np.array([*np.asarray(fingers_world, dtype=np.float64)[:2], 0.0])
    if not np.all(np.isfinite(fx)) or np.linalg.norm(fx) < 1e-9:
        raise MotionError(f"press_candidate: fingers_world must be a horizontal direction, got {list(fingers_world)}")
    fx /= np.linalg.norm(fx)
    V = obj.mesh_world().vertices
    top, bottom = float(V[:, 2].max()), float(V[:, 2].min())
    centre = 0.5 * (V.min(axis=0) + V.max(axis=0))
    depth = max(min(depth_m, top - bottom - PRESS_TABLE_MARGIN_M), PRESS_MIN_DEPTH_M)
    down = np.array([0.0, 0.0, -1.0])
    pitch = rotation_about(np.array([0.0, 1.0, 0.0]), -np.radians(pitch_deg))  # the fingers tilt down
    R = np.column_stack([fx, np.cross(down, fx), down]) @ pitch

    def tips_palm(f: float) -> np.ndarray:
        return hand.fingertips_world(np.eye(4), np.array([f] * 4 + [0.0, 0.0]))[:4]

    half = tips_palm(0.35)[1:4]  # ring, middle and index half closed: the lowest touches the top
    lowest = half[int(np.argmin((half @ R.T)[:, 2]))]
    p = np.array([centre[0], centre[1], top]) - R @ lowest
    p[2] -= lower_m
    fs = np.linspace(0.0, 1.3, 261)
    tip_z = np.array([(tips_palm(f) @ R.T)[:, 2] + p[2] for f in fs])  # (F, 4) world heights
    q_open, q_press = np.zeros(6), np.zeros(6)
    pressing = 0
    for i in PRESS_FINGERS:
        touch = np.flatnonzero(tip_z[:, i] <= top)
        press = np.flatnonzero(tip_z[:, i] <= top - depth)
        if not len(touch) or not len(press):
            continue  # this finger's arc never reaches that deep: it stays open
        q_open[i] = max(0.0, fs[touch[0]] - PRESS_OPEN_MARGIN_RAD)
        q_press[i] = fs[press[0]]
        pressing += 1
    if pressing < MIN_PRESSING_FINGERS:
        raise MotionError(f"press_candidate: only {pressing} fingertips reach {depth * 1000:.1f} mm under the top of "
                          f"{obj.name!r} (need {MIN_PRESSING_FINGERS}); lower the palm (lower_m)")
    T_world_palm = np.eye(4)
    T_world_palm[:3, :3], T_world_palm[:3, 3] = R, p
    return GraspCandidate(np.linalg.inv(obj.T_world_obj) @ T_world_palm, 1.0, q_press, q_open, label)


def slide_trajectory(T_world_obj: np.ndarray, direction_world: Sequence[float], distance_m: float,
                     speed_m_s: float = SLIDE_SPEED_M_S, dt_s: float = SLIDE_DT_S) -> np.ndarray:
    """(N, 4, 4) poses of the object dragged `distance_m` along the horizontal `direction_world`
    (x, y) from `T_world_obj`, its orientation kept, at `speed_m_s` on average with a smooth start
    and stop (the smoothstep 3s^2 - 2s^3), sampled every `dt_s`."""
    if not (np.isfinite(distance_m) and distance_m > 0 and speed_m_s > 0 and dt_s > 0):
        raise MotionError(f"slide_trajectory: distance, speed and dt must be positive, got {distance_m}, {speed_m_s}, {dt_s}")
    d = np.array([*np.asarray(direction_world, dtype=np.float64)[:2], 0.0])
    if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
        raise MotionError(f"slide_trajectory: direction_world must be a horizontal direction, got {list(direction_world)}")
    d /= np.linalg.norm(d)
    n = max(2, int(np.ceil(distance_m / speed_m_s / dt_s)) + 1)
    s = np.linspace(0.0, 1.0, n)
    s = s * s * (3.0 - 2.0 * s)
    out = np.repeat(np.asarray(T_world_obj, dtype=np.float64)[None], n, axis=0)
    out[:, :3, 3] += (s * distance_m)[:, None] * d[None]
    return out


#: How far (m) past a table edge a drag to it leaves the object (its outermost point): a pinch of
#: the part that overhangs needs room for the thumb under it; at most a third of the object's
#: width across the edge, so that its centre of mass stays over the table.
EDGE_OVERHANG_M = 0.03
#: Where along an edge the drags may end: the object's x plus these offsets (m), kept this far
#: inside the table's ends.
EDGE_X_OFFSETS_M = (-0.35, -0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0)
EDGE_END_MARGIN_M = 0.1


def edge_drags(obj: KnownObject, table: KnownObject, overhang_m: float = EDGE_OVERHANG_M,
               x_offsets_m: Sequence[float] = EDGE_X_OFFSETS_M,
               toward_xy: Sequence[float] | None = None) -> list[tuple[np.ndarray, float]]:
    """Drags (horizontal unit direction (2,), distance m) that leave `obj` overhanging one of the
    table's two long edges (the sides along x, y = min and max of its top) by `overhang_m` (at
    most a third of its extent across the edge), ending at its x plus each of `x_offsets_m`;
    shortest first, or with `toward_xy` (a point, e.g. the arm's base) those ending nearest it
    first. The planner decides which the arm can do and which meet another object."""
    if overhang_m <= 0:
        raise MotionError(f"edge_drags: overhang_m must be positive, got {overhang_m}")
    V = obj.mesh_world().vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    c = 0.5 * (lo + hi)
    TV = table.mesh_world().vertices
    tlo, thi = TV.min(axis=0), TV.max(axis=0)
    out: list[tuple[np.ndarray, float]] = []
    for side in (-1.0, 1.0):
        edge_y = tlo[1] if side < 0 else thi[1]
        reach_y = (c[1] - lo[1]) if side < 0 else (hi[1] - c[1])  # centre to its outermost point
        over = min(overhang_m, (hi[1] - lo[1]) / 3.0)
        y_end = edge_y + side * (over - reach_y)
        for dx in x_offsets_m:
            x_end = float(np.clip(c[0] + dx, tlo[0] + EDGE_END_MARGIN_M, thi[0] - EDGE_END_MARGIN_M))
            move = np.array([x_end - c[0], y_end - c[1]])
            dist = float(np.linalg.norm(move))
            if dist > 1e-3:
                out.append((move / dist, dist))
    if toward_xy is None:
        out.sort(key=lambda item: item[1])
    else:
        p = np.asarray(toward_xy, dtype=np.float64)[:2]
        out.sort(key=lambda item: (float(np.linalg.norm(c[:2] + item[0] * item[1] - p)), item[1]))
    return out
