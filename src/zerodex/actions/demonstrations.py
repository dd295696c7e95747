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
from zerodex.geometry.se3 import invert, rigid_transform, rotation_about, transform_points

#: Sample rate of the scripted demonstrations (Hz): 50 Hz, 20 ms, 4 samples per 80 ms.
DEMO_RATE_HZ = 50.0
UP = np.array([0.0, 0.0, 1.0])
#: Speed of the hammer's face when it reaches its strike keyframe (m/s), and how many strikes: the
#: hammer scenario drives its peg 4 to 9 mm per strike at 0.5 m/s (the full 1.4 cm at 1 m/s): four
#: strikes at 0.5 m/s drive it 11.7 mm on seed 0 (the `demo_check` with the compliant drive), three
#: 9.0 mm (its 1 cm missed). At 0.7 m/s the planned follow-through asked 20 to 33
#: rad/s^2 of the xArm7's joints (limit 20) on most grasps of tuning seeds 100-104.
STRIKE_SPEED_M_S = 0.5
HAMMER_STRIKES = 4
#: The strike's planned follow-through below the peg's top (m) and its duration (s): the face
#: decelerates from STRIKE_SPEED_M_S at the top to rest 2.5 cm lower (peak about 7 m/s^2, no
#: overshoot of the quintic), above the board (the peg stands 4.6 to 6.5 cm out of it on hammer
#: seeds 0 and 100-104).
HAMMER_FOLLOW_M, HAMMER_FOLLOW_S = 0.025, 0.125
#: The hammer strikes pitched, its grip end raised this far above level (deg; the face tilted as
#: much): held level at the peg top's height, the hand and the wrist met the table in the
#: follow-through (the second cause of rejected hammer grasps on the tuning seeds).
HAMMER_PITCH_DEG = 15.0
#: How far above the table the bristles' bottom runs in the sweep's stroke (m): they skim it. The
#: debris are 8 to 18 mm across, so they are still pushed; pressing 2 mm into the table, as an
#: earlier version did, levered the broom in the hand of a position-controlled arm until it slipped.
SWEEP_SKIM_M = 0.002


def pour_demo(T_world_kettle: np.ndarray, tip_kettle: np.ndarray, opening_world: np.ndarray, source: str,
              name: str = "pour", rate_hz: float = DEMO_RATE_HZ) -> AtomicAction:
    """Pour: the kettle, upright, its spout tip 6 cm short of the opening (towards the kettle) and
    10 cm above it, tilts about its own y axis by 55 degrees in 2.0 s while the tip moves to 5 cm
    above the opening centre, and holds the pour for 1.0 s. It ends tilted and held (`ends_held`):
    the pour is the tilted kettle over the opening, which is what the scene judges (no liquid is
    simulated).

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
                   frames, rate_hz, tip0, opening, "kettle", source, "end", ends_held=True)


def sweep_demo(T_world_broom: np.ndarray, tip_broom: np.ndarray, debris_world: np.ndarray, pan_world: np.ndarray,
               table_top_z_m: float, source: str, name: str = "sweep", rate_hz: float = DEMO_RATE_HZ) -> AtomicAction:
    """Sweep: the broom, standing on its bristles as it lies but turned broadside to the stroke (its
    head across the line from the debris to the pan), hovers 4 cm up and 10 cm behind the
    debris (against the stroke), comes down to skim the table (SWEEP_SKIM_M) 8 cm behind it in
    0.7 s, strokes through the debris centre to the dustpan's pan at 0.2 m/s on average, then
    lifts 5 cm in 0.5 s.

    The contact point is the bristles' centre at their bottom. Xs: the contact point at the
    debris centre (on the table); Xe: at the stroke's end (the pan centre's xy, table height).
    single_anchor "start": one scene point (the debris) takes Xs, the stroke runs along the
    broom's present heading as it ran in the demonstration. Stretched (`AtomicAction.stretch`):
    with two scene points the stroke beyond the debris ends at the pan however far it lies.
    """
    T_rest = rigid_transform(T_world_broom, "T_world_broom")
    tip = _vec(tip_broom)
    contact_tool = np.array([tip[0], tip[1], 0.0])
    z_table = float(table_top_z_m)
    debris = np.array([*_vec(debris_world)[:2], z_table])
    pan = np.array([*_vec(pan_world)[:2], z_table])
    d = _horizontal(pan - debris)
    # broadside: the head's long axis (the broom's x) across the stroke, on the side nearest the
    # broom's present heading, so that the whole length of the bristles pushes
    x_now = _horizontal(T_rest[:3, 0])
    across = np.cross(UP, d)
    R = _yawed_towards(T_rest[:3, :3], across if across @ x_now >= 0 else -across)
    skim = SWEEP_SKIM_M

    def at(c: np.ndarray) -> np.ndarray:
        return pose(R, c - R @ contact_tool)

    stroke_start = debris - 0.08 * d
    stroke_s = float(np.linalg.norm(pan - stroke_start)) / 0.2
    frames = [
        Keyframe(0.0, at(debris - 0.10 * d + 0.04 * UP)),
        Keyframe(0.7, at(stroke_start + skim * UP)),
        Keyframe(0.7 + stroke_s, at(pan + skim * UP)),
        Keyframe(1.2 + stroke_s, at(pan + 0.05 * UP)),
    ]
    return _action(name, "sweep", "touch down behind the debris and stroke through it into the dustpan at 0.2 m/s, then lift",
                   frames, rate_hz, debris, pan, "broom", source, "start", stretch=True)


def hammer_demo(T_world_hammer: np.ndarray, tip_hammer: np.ndarray, peg_top_world: np.ndarray, source: str,
                name: str = "hammer", rate_hz: float = DEMO_RATE_HZ) -> AtomicAction:
    """Hammer: the striking face down, 10 cm above the peg top (the hammer rolled 90 degrees about
    its handle from how it lies and its grip end raised HAMMER_PITCH_DEG: the carry to the skill's
    start does the turn, re-timed), held 0.3 s, then HAMMER_STRIKES strikes: down in 0.25 s to the
    peg top, still moving at STRIKE_SPEED_M_S there, on through HAMMER_FOLLOW_M in HAMMER_FOLLOW_S
    (the peg stops the head in physics; the plan decelerates at about 7 m/s^2 and stays clear of
    the board), and back up to 10 cm in 0.5 s.

    The turn is not part of the skill: a 90 degree roll at the strike's pace asks more than the
    xArm7's 180 deg/s of joint 6, and a free carry can roll at its own pace.

    tip_hammer: (3,) the striking face centre in the hammer frame (face at +y). Xs: the face centre
    above the peg at the start; Xe: the peg top (the first impact). The anchors are vertical, so
    the yaw is the hammer's present heading; single_anchor "end": the peg top takes Xe.
    """
    T_rest = rigid_transform(T_world_hammer, "T_world_hammer")
    tip, top = _vec(tip_hammer), _vec(peg_top_world)
    R_face_down = T_rest[:3, :3] @ rot_x(np.radians(-90.0))
    # pitch about the horizontal axis across the handle (hammer x), the grip end (+x) going up
    handle = _horizontal(R_face_down[:, 0])
    R_strike = rotation_about(np.cross(UP, handle), -np.radians(HAMMER_PITCH_DEG)) @ R_face_down

    def face_at(p: np.ndarray) -> np.ndarray:
        return pose(R_strike, p - R_strike @ tip)

    above = top + 0.10 * UP
    frames = [Keyframe(0.0, face_at(above)), Keyframe(0.3, face_at(above))]
    t = 0.3
    for _ in range(HAMMER_STRIKES):
        frames += [
            Keyframe(t + 0.25, face_at(top), (0.0, 0.0, -STRIKE_SPEED_M_S)),
            Keyframe(t + 0.25 + HAMMER_FOLLOW_S, face_at(top - HAMMER_FOLLOW_M * UP)),
            Keyframe(t + 0.75 + HAMMER_FOLLOW_S, face_at(above)),
        ]
        t += 0.75 + HAMMER_FOLLOW_S
    return _action(name, "hammer", f"face down over the peg, the grip {HAMMER_PITCH_DEG:g} degrees up, strike it "
                   f"{HAMMER_STRIKES} times, {STRIKE_SPEED_M_S} m/s at impact",
                   frames, rate_hz, above, top, "hammer", source, "end")


#: The wok toss (docs/actions.md): where the toss starts, above where the wok stands (m), so that
#: the lowest point of the throw stays clear of the burner; the throw's rise (m) and duration (s),
#: the upward speed it leaves the food with (m/s), and how far down from the top the wok falls away
#: under the flying food (m) and in how long (s); then it comes down to the start under the falling
#: food (catching it) and holds.
TOSS_START_HEIGHT_M = 0.10
TOSS_RISE_M, TOSS_RISE_S, TOSS_RELEASE_M_S = 0.13, 0.36, 0.88
TOSS_FALL_M, TOSS_FALL_S = 0.065, 0.22
TOSS_CATCH_S, TOSS_HOLD_S = 0.6, 0.8


def wok_toss_demo(T_world_wok: np.ndarray, centre_wok: np.ndarray, source: str, name: str = "wok_toss",
                  rate_hz: float = DEMO_RATE_HZ, tool_category: str = "wok") -> AtomicAction:
    """Wok toss, a vertical throw: the wok, level and lifted TOSS_START_HEIGHT_M above where it
    stands (clear of the burner: the skill starts in the air), rises TOSS_RISE_M in TOSS_RISE_S and
    is still moving up at TOSS_RELEASE_M_S there; it then decelerates faster than gravity, so the
    food flies on while the wok falls away TOSS_FALL_M from the top (TOSS_FALL_S); it goes on down
    to the start in TOSS_CATCH_S under the falling food and holds TOSS_HOLD_S while it lands.
    Measured in physics with an ideal grip (the wok driven along the poses, the food moved by
    contact only; wok_toss seed 0): every piece's centre rises 2.0-2.7 cm above the rim in the
    wok's frame for 0.05-0.07 s and lands back in the wok.

    centre_wok: (3,) the wok's centre (its cooking surface) in the wok frame, handle along +x.
    Xs: the wok centre where it stands (TOSS_START_HEIGHT_M below the skill's first pose: the apply
    point, the food, takes it, so the toss starts that high above the food); Xe: the wok centre at
    the top of the throw. single_anchor "start".
    """
    T_rest = rigid_transform(T_world_wok, "T_world_wok")
    centre = _vec(centre_wok)
    R = T_rest[:3, :3]

    def centred(c: np.ndarray) -> np.ndarray:
        return pose(R, c - R @ centre)

    c0 = transform_points(T_rest, centre)
    start = c0 + TOSS_START_HEIGHT_M * UP
    top = start + TOSS_RISE_M * UP
    t = [0.0, TOSS_RISE_S, TOSS_RISE_S + TOSS_FALL_S]
    t += [t[-1] + TOSS_CATCH_S, t[-1] + TOSS_CATCH_S + TOSS_HOLD_S]
    frames = [
        Keyframe(t[0], centred(start)),
        Keyframe(t[1], centred(top), tuple(TOSS_RELEASE_M_S * UP)),
        Keyframe(t[2], centred(top - TOSS_FALL_M * UP)),
        Keyframe(t[3], centred(start)),
        Keyframe(t[4], centred(start)),
    ]
    return _action(name, "wok_toss", f"a vertical throw from {TOSS_START_HEIGHT_M:g} m above the burner: up {TOSS_RISE_M:g} m, "
                   f"leaving the food at {TOSS_RELEASE_M_S:g} m/s, the wok falls away and catches it",
                   frames, rate_hz, c0, top, tool_category, source, "start")


def _action(name: str, category: str, description: str, frames: list[Keyframe], rate_hz: float,
            Xs_world: np.ndarray, Xe_world: np.ndarray, tool_category: str, source: str, single_anchor: str,
            stretch: bool = False, ends_held: bool = False) -> AtomicAction:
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
        stretch=stretch,
        ends_held=ends_held,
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
