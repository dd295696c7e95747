"""Scripted demonstrations of the four built-in skills: keyframes of the tool's motion in a scene
(the tool's pose, its functional tip, the points it acts on), smoothed by `keyframes.smooth_keyframes`
at DEMO_RATE_HZ and stored relative to the tool's first pose. The scenes come from the simulator
through `zerodex actions record --from-sim` (docs/actions.md); nothing here reads a simulator.

Each script states its timings; the peak speeds they give are in docs/actions.md.
"""

from __future__ import annotations

import numpy as np

from zerodex.actions.action import AtomicAction, relative_to_start
from zerodex.actions.errors import ActionError
from zerodex.actions.keyframes import Keyframe, pose, rot_x, rot_y, smooth_keyframes
from zerodex.geometry.se3 import invert, rigid_transform, transform_points

#: Sample rate of the scripted demonstrations (Hz): 50 Hz, 20 ms, 4 samples per 80 ms.
DEMO_RATE_HZ = 50.0
UP = np.array([0.0, 0.0, 1.0])
#: Speed of the hammer's face when it reaches its strike keyframe (m/s): the peak of the strike
#: stays under the xArm7's 1 m/s tool speed.
STRIKE_SPEED_M_S = 0.6


def pour_demo(T_world_kettle: np.ndarray, tip_kettle: np.ndarray, opening_world: np.ndarray, source: str,
              name: str = "pour", rate_hz: float = DEMO_RATE_HZ) -> AtomicAction:
    """Pour: the kettle, upright, its spout tip 6 cm short of the opening (towards the kettle) and
    10 cm above it, tilts about its own y axis by 55 degrees in 2.0 s while the tip moves to 5 cm
    above the opening centre, and holds the pour for 1.0 s (it ends tilted: a HOLD plan keeps it so).

    T_world_kettle: the kettle as it stands (its +x, the spout side, is turned towards the opening);
    tip_kettle: (3,) the spout tip in the kettle frame. Xs: the spout tip at the start; Xe: the
    opening centre. single_anchor "end": one scene point (the opening) takes Xe.
    """
    T_rest = rigid_transform(T_world_kettle, "T_world_kettle")
    tip, opening = _vec(tip_kettle), _vec(opening_world)
    heading = _horizontal(opening - T_rest[:3, 3])
    R0 = _yawed_towards(T_rest[:3, :3], heading)
    tip0 = opening - 0.06 * heading + 0.10 * UP
    K0 = pose(R0, tip0 - R0 @ tip)
    R1 = R0 @ rot_y(np.radians(55.0))
    K1 = pose(R1, opening + 0.05 * UP - R1 @ tip)
    frames = [Keyframe(0.0, K0), Keyframe(2.0, K1), Keyframe(3.0, K1)]
    return _action(name, "pour", "tilt the kettle 55 degrees over the opening in 2.0 s and hold the pour for 1.0 s",
                   frames, rate_hz, tip0, opening, "kettle", source, "end")


def sweep_demo(T_world_broom: np.ndarray, tip_broom: np.ndarray, debris_world: np.ndarray, pan_world: np.ndarray,
               table_top_z_m: float, source: str, name: str = "sweep", rate_hz: float = DEMO_RATE_HZ) -> AtomicAction:
    """Sweep: the broom, standing on its bristles as it lies, hovers 4 cm up and 10 cm behind the
    debris (against the stroke), touches down 8 cm behind it in 0.7 s, strokes through the debris
    centre to the dustpan's pan at 0.2 m/s on average, then lifts 5 cm in 0.5 s.

    The contact point is the bristles' centre at their bottom. Xs: the contact point at the
    debris centre (on the table); Xe: at the stroke's end (the pan centre's xy, table height).
    single_anchor "start": one scene point (the debris) takes Xs, the stroke runs along the
    broom's present heading as it ran in the demonstration.
    """
    T_rest = rigid_transform(T_world_broom, "T_world_broom")
    tip = _vec(tip_broom)
    contact_tool = np.array([tip[0], tip[1], 0.0])
    R = T_rest[:3, :3]
    z_table = float(table_top_z_m)
    debris = np.array([*_vec(debris_world)[:2], z_table])
    pan = np.array([*_vec(pan_world)[:2], z_table])
    d = _horizontal(pan - debris)
    press = -0.002

    def at(c: np.ndarray) -> np.ndarray:
        return pose(R, c - R @ contact_tool)

    stroke_start = debris - 0.08 * d
    stroke_s = float(np.linalg.norm(pan - stroke_start)) / 0.2
    frames = [
        Keyframe(0.0, at(debris - 0.10 * d + 0.04 * UP)),
        Keyframe(0.7, at(stroke_start + press * UP)),
        Keyframe(0.7 + stroke_s, at(pan + press * UP)),
        Keyframe(1.2 + stroke_s, at(pan + 0.05 * UP)),
    ]
    return _action(name, "sweep", "touch down behind the debris and stroke through it into the dustpan at 0.2 m/s, then lift",
                   frames, rate_hz, debris, pan, "broom", source, "start")


def hammer_demo(T_world_hammer: np.ndarray, tip_hammer: np.ndarray, peg_top_world: np.ndarray, source: str,
                name: str = "hammer", rate_hz: float = DEMO_RATE_HZ) -> AtomicAction:
    """Hammer: the hammer, lying on its side as on the table, rolls 90 degrees about its handle in
    1.4 s so that the striking face points down with the face 10 cm above the peg top, then strikes
    twice: down in 0.2 s to 1 cm (then 2.5 cm) below the top, still moving at STRIKE_SPEED_M_S
    there, stopped within 0.2 s, and back up to 10 cm in 0.5 s.

    tip_hammer: (3,) the striking face centre in the hammer frame (face at +y). Xs: the face centre
    above the peg at the end of the roll; Xe: the peg top (the first impact). The anchors are
    vertical, so the yaw is the hammer's present heading; single_anchor "end": the peg top takes Xe.
    """
    T_rest = rigid_transform(T_world_hammer, "T_world_hammer")
    tip, top = _vec(tip_hammer), _vec(peg_top_world)
    R_lying = T_rest[:3, :3]
    R_strike = R_lying @ rot_x(np.radians(-90.0))

    def face_at(R: np.ndarray, p: np.ndarray) -> np.ndarray:
        return pose(R, p - R @ tip)

    start_face = top + np.array([0.0, 0.0, 0.16])
    above = top + 0.10 * UP
    frames = [Keyframe(0.0, face_at(R_lying, start_face)), Keyframe(1.4, face_at(R_strike, above))]
    t = 1.4
    for depth in (0.01, 0.025):
        frames += [
            Keyframe(t + 0.2, face_at(R_strike, top - depth * UP), (0.0, 0.0, -STRIKE_SPEED_M_S)),
            Keyframe(t + 0.4, face_at(R_strike, top - (depth + 0.01) * UP)),
            Keyframe(t + 0.9, face_at(R_strike, above)),
        ]
        t += 0.9
    return _action(name, "hammer", f"roll the face down over the peg and strike it twice, {STRIKE_SPEED_M_S} m/s at impact",
                   frames, rate_hz, above, top, "hammer", source, "end")


def wok_toss_demo(T_world_wok: np.ndarray, centre_wok: np.ndarray, source: str, name: str = "wok_toss",
                  rate_hz: float = DEMO_RATE_HZ, tool_category: str = "wok") -> AtomicAction:
    """Wok toss: from where the wok stands, lift it 6 cm in 0.8 s, push it 4 cm away from the
    handle in 0.4 s, then the toss: in 150 ms pull it back 7 cm towards the handle and 2 cm up while
    the far rim tips up 10 degrees, level it again back over the start in 0.4 s and hold 0.6 s for
    the food to land.

    centre_wok: (3,) the wok's centre (its cooking surface) in the wok frame, handle along +x.
    Xs: the wok centre at the start; Xe: at the end of the pull-back (the toss's extreme).
    single_anchor "start": one scene point (the food or the wok's place) takes Xs.
    """
    T_rest = rigid_transform(T_world_wok, "T_world_wok")
    centre = _vec(centre_wok)
    R = T_rest[:3, :3]
    x = _horizontal(R[:, 0])

    def centred(Rk: np.ndarray, c: np.ndarray) -> np.ndarray:
        return pose(Rk, c - Rk @ centre)

    c0 = transform_points(T_rest, centre)
    up = c0 + 0.06 * UP
    R_flick = R @ rot_y(np.radians(10.0))
    extreme = up + 0.03 * x + 0.02 * UP
    frames = [
        Keyframe(0.0, centred(R, c0)),
        Keyframe(0.8, centred(R, up)),
        Keyframe(1.2, centred(R, up - 0.04 * x)),
        Keyframe(1.35, centred(R_flick, extreme)),
        Keyframe(1.75, centred(R, up)),
        Keyframe(2.35, centred(R, up)),
    ]
    return _action(name, "wok_toss", "lift, push away, then a 150 ms pull-back and flick that tosses the food, level and hold",
                   frames, rate_hz, c0, extreme, tool_category, source, "start")


def _action(name: str, category: str, description: str, frames: list[Keyframe], rate_hz: float,
            Xs_world: np.ndarray, Xe_world: np.ndarray, tool_category: str, source: str, single_anchor: str) -> AtomicAction:
    T_world_tool = smooth_keyframes(frames, rate_hz)
    T_tool0_world = invert(T_world_tool[0])
    return AtomicAction(
        name=name,
        category=category,
        description=description,
        rate_hz=rate_hz,
        poses=relative_to_start(T_world_tool),
        Xs=transform_points(T_tool0_world, Xs_world),
        Xe=transform_points(T_tool0_world, Xe_world),
        tool_category=tool_category,
        source=source,
        up_tool=T_tool0_world[:3, :3] @ UP,
        single_anchor=single_anchor,
    )


def _vec(v: np.ndarray) -> np.ndarray:
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ActionError(f"demonstration: expected a finite 3-vector, got {np.asarray(v).tolist()}")
    return arr


def _horizontal(v: np.ndarray) -> np.ndarray:
    h = np.array([v[0], v[1], 0.0])
    n = float(np.linalg.norm(h))
    if n < 1e-9:
        raise ActionError(f"demonstration: direction {np.asarray(v).tolist()} has no horizontal part")
    return h / n


def _yawed_towards(R: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """R turned about world z so that its x axis's horizontal part points along `heading`."""
    x = _horizontal(R[:, 0])
    angle = float(np.arctan2(np.cross(x, heading)[2], x @ heading))
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ R
