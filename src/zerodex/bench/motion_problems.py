"""Motion problems drawn from the simulated scenarios, for `zerodex motion plan` and `bench motion`.

A problem is what the motion stage would receive in the pipeline: the known objects of the
scene (never the simulator itself), the object to move, grasp candidates and an object
trajectory. Two stand-ins fill in for stages that are not built yet, and say so:
    grasps      candidates from above the object's bounding box, 8 yaws x 2 pitches (the
                grasp package will replace them)
    trajectory  a lift, move and lower transfer to 3 cm above the destination's top, where the
                hand lets go (actions/ will replace it)
Scenario roles: the object moved is the `tool` when there is one, else the `target`; the place is
above the `destination`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zerodex.known_objects import KnownObject
from zerodex.motion import GraspCandidate
from zerodex.robot import normalized_to_rad

#: Transfer speed of the stand-in object trajectory (m/s) and its sample period (s).
TRANSFER_SPEED_M_S = 0.25
TRANSFER_DT_S = 0.05
#: Height the object is lifted to above everything it passes, and the release height above the place.
LIFT_CLEARANCE_M = 0.10
RELEASE_HEIGHT_M = 0.03
#: Palm stand-off above the object's top for a top-down grasp, and the stand-in closure (0..1).
TOP_GRASP_STANDOFF_M = 0.01
STAND_IN_CLOSURE = 0.5
#: How far the fingers reach from the palm centre along the palm x axis, how far the half-closed
#: fingers curl below the palm, and the clearance their tips keep from the table (m).
FINGER_REACH_M = 0.10
FINGER_CURL_M = 0.06
FINGERTIP_TABLE_CLEARANCE_M = 0.02


@dataclass(frozen=True, eq=False)
class MotionProblem:
    """One scenario's pick-and-place for the motion stage (see the module docstring)."""

    scenario: str
    seed: int
    known: tuple[KnownObject, ...]
    T_world_base: np.ndarray
    object_name: str
    destination: str | None
    candidates: tuple[GraspCandidate, ...]
    T_world_obj_traj: np.ndarray
    dt_s: float


def scenario_problem(scenario: str, seed: int, scene=None) -> MotionProblem:
    """The motion problem of a scenario and seed (builds the scene unless one is given)."""
    from zerodex.sim.known import known_objects_from_scene
    from zerodex.sim.scene import make_scene

    if scene is None:
        scene = make_scene(scenario, seed, n_cameras=1)
    known = known_objects_from_scene(scene)
    roles = scene.roles
    mover = (roles.get("tool") or roles.get("target") or (None,))[0]
    if mover is None:
        raise ValueError(f"scenario {scenario!r} names no tool or target to move")
    destination = (roles.get("destination") or (None,))[0]
    by_name = {o.name: o for o in known}
    obj = by_name[mover]
    T_world_base = scene.robot.T_world_base()
    if destination is not None:
        lo, hi = _bounds(by_name[destination])
        place_xy = (lo[:2] + hi[:2]) / 2
        place_top_z = float(hi[2])
    else:
        place_xy = obj.T_world_obj[:2, 3] + np.array([0.0, 0.2])
        place_top_z = float(_bounds(obj)[0][2])
    others = [o for o in known if o.name not in (mover, "table")]
    traj = transfer_trajectory(obj, place_xy, place_top_z, others)
    table_top = float(_bounds(by_name["table"])[1][2]) if "table" in by_name else None
    candidates = tuple(top_down_candidates(obj, table_top_z_m=table_top))
    return MotionProblem(scenario, int(seed), known, T_world_base, mover, destination, candidates, traj, TRANSFER_DT_S)


def top_down_candidates(
    obj: KnownObject,
    n_yaw: int = 8,
    pitches_deg: tuple[float, ...] = (45.0, 0.0),
    closure: float = STAND_IN_CLOSURE,
    table_top_z_m: float | None = None,
) -> list[GraspCandidate]:
    """Grasps from above: fingers at `n_yaw` headings about z, tilted down by each pitch (0: palm
    flat facing down; 45: fingers pointing down and forward, the wrist higher), the palm facing
    the bounding box's centre from TOP_GRASP_STANDOFF_M outside it, and the fingertips kept
    FINGERTIP_TABLE_CLEARANCE_M above the table when its height is given.

    With this hand the fingers point along the flange axis, so a flat top grasp puts the wrist at
    palm height; tilted ones lift it over neighbours. Scores favour tilted grasps with the fingers
    pointing away from the robot (+x)."""
    lo, hi = _bounds(obj)
    centre = (lo + hi) / 2
    half = (hi - lo) / 2
    hand = normalized_to_rad(np.full(6, closure))
    T_obj_world = np.linalg.inv(obj.T_world_obj)
    out = []
    for pitch_deg in pitches_deg:
        p = math.radians(pitch_deg)
        for k in range(n_yaw):
            yaw = 2 * math.pi * k / n_yaw
            cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(p), math.sin(p)
            x = np.array([cy * cp, sy * cp, -sp])  # fingers
            z = np.array([-cy * sp, -sy * sp, -cp])  # palm normal, towards the object
            pos = centre - z * (float(np.abs(z) @ half) + TOP_GRASP_STANDOFF_M)
            if table_top_z_m is not None:
                pos[2] = max(pos[2], table_top_z_m + FINGERTIP_TABLE_CLEARANCE_M + FINGER_REACH_M * sp + FINGER_CURL_M * cp)
            T_world_palm = np.eye(4)
            T_world_palm[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
            T_world_palm[:3, 3] = pos
            score = 0.5 * (1 + math.cos(yaw)) * (1.0 if pitch_deg > 0 else 0.8)
            label = f"pitch{int(round(pitch_deg))}_yaw{int(round(math.degrees(yaw)))}"
            out.append(GraspCandidate(T_obj_world @ T_world_palm, score, hand, label=label))
    return out


def transfer_trajectory(
    obj: KnownObject,
    place_xy_world: np.ndarray,
    place_top_z_m: float,
    others: list[KnownObject] = (),
    speed_m_s: float = TRANSFER_SPEED_M_S,
    dt_s: float = TRANSFER_DT_S,
) -> np.ndarray:
    """(T, 4, 4) object poses: lift, move above the place, lower to RELEASE_HEIGHT_M above its top.

    The travel height clears the object's start, the place and every other object by
    LIFT_CLEARANCE_M; the object keeps its orientation."""
    T0 = obj.T_world_obj
    lo, hi = _bounds(obj)
    below = T0[2, 3] - lo[2]  # object origin above its lowest point
    z_end = place_top_z_m + RELEASE_HEIGHT_M + below
    tops = [hi[2], place_top_z_m] + [float(_bounds(o)[1][2]) for o in others]
    z_travel = max(tops) + LIFT_CLEARANCE_M + below
    z_travel = max(z_travel, T0[2, 3] + LIFT_CLEARANCE_M, z_end)
    p0 = T0[:3, 3]
    corners = [p0, np.array([p0[0], p0[1], z_travel]), np.array([place_xy_world[0], place_xy_world[1], z_travel]),
               np.array([place_xy_world[0], place_xy_world[1], z_end])]
    points = [p0]
    for a, b in zip(corners[:-1], corners[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / (speed_m_s * dt_s))))
        points.extend(a + (b - a) * (i / n) for i in range(1, n + 1))
    traj = np.repeat(T0[None], len(points), axis=0)
    traj[:, :3, 3] = np.array(points)
    return traj


def _bounds(obj: KnownObject) -> tuple[np.ndarray, np.ndarray]:
    v = obj.mesh_world().vertices
    return v.min(axis=0), v.max(axis=0)
