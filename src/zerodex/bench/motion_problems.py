"""Motion problems drawn from the simulated scenarios, for `zerodex motion plan` and `bench motion`.

A problem is what the motion stage would receive in the pipeline: the known objects of the
scene (never the simulator itself), the object to move, grasp candidates and an object
trajectory. Two stand-ins fill in for stages that are not built yet, and say so:
    grasps      candidates from above the object's bounding box, 8 yaws x 2 pitches (the
                grasp package will replace them)
    trajectory  a lift, move and lower transfer to 3 cm above the destination's top, where the
                hand lets go (`zerodex.actions.transfer_trajectory`)
    tool skills parametric pour, sweep, hammer and wok-toss paths of the moved object
                (`tool_trajectory`), aligned in the scene: the object is carried freely to the
                skill's start above its rest, the skill keeps its timing (binding), and the object
                is put down freely where it was; they stand in for the Bag of Atomic Actions'
                stored skills, which are not built yet
Scenario roles: the object moved is the `tool` when there is one, else the `target`; the place is
above the `destination`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zerodex.actions.transfer import LIFT_CLEARANCE_M, RELEASE_HEIGHT_M, TRANSFER_DT_S, TRANSFER_SPEED_M_S
from zerodex.actions.transfer import transfer_trajectory as _transfer
from zerodex.known_objects import KnownObject
from zerodex.motion import GraspCandidate
from zerodex.robot import normalized_to_rad

__all__ = ["LIFT_CLEARANCE_M", "RELEASE_HEIGHT_M", "TOOL_SKILLS", "TRANSFER_DT_S", "TRANSFER_SPEED_M_S", "MotionProblem",
           "ToolProblem", "held_path_obstacles", "scenario_problem", "tool_trajectory", "top_down_candidates",
           "transfer_trajectory"]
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


def _bounds(obj: KnownObject) -> tuple[np.ndarray, np.ndarray]:
    v = obj.mesh_world().vertices
    return v.min(axis=0), v.max(axis=0)


def transfer_trajectory(obj: KnownObject, place_xy_world: np.ndarray, place_top_z_m: float,
                        others: list[KnownObject] = (), speed_m_s: float = TRANSFER_SPEED_M_S,
                        dt_s: float = TRANSFER_DT_S) -> np.ndarray:
    """(T, 4, 4) poses of `zerodex.actions.transfer_trajectory` (the one copy of its geometry)."""
    return _transfer(obj, place_xy_world, place_top_z_m, others, speed_m_s, dt_s).T_world_obj


TOOL_SKILLS = ("pour", "sweep", "hammer", "wok_toss")
#: Sample period of the tool trajectories (s), the height of a skill's start above the object's
#: rest (m) and the free carry's speed (m/s).
TOOL_DT_S = 0.05
SKILL_HEIGHT_M = 0.15
TOOL_CARRY_SPEED_M_S = 0.25


@dataclass(frozen=True, eq=False)
class ToolProblem:
    """A tool trajectory: (T, 4, 4) object poses every `dt_s`, samples [start, stop) binding."""

    skill: str
    T_world_obj_traj: np.ndarray
    dt_s: float
    binding_range: tuple[int, int]


def tool_trajectory(obj: KnownObject, skill: str, table_top_z_m: float, dt_s: float = TOOL_DT_S) -> ToolProblem:
    """A parametric skill for the moved object, aligned above where it rests:
        pour      tilt 90 deg about world x at SKILL_HEIGHT_M, hold, tilt back (3 s)
        sweep     down to 2 cm above the table, sweep 25 cm along y and back (2 s)
        hammer    wind up (pitch back 40 deg, up 6 cm, 0.8 s), strike down 12 cm in 0.35 s, hold
        wok_toss  two cycles of 4 cm forward-back with 12 deg tilt, 1 Hz (2 s)
    Every motion follows a smooth (cosine) profile so the skill starts and ends at rest. The
    carry to the skill's start and the put-down after it are straight lines at 0.25 m/s (free,
    re-timed by the planner)."""
    if skill not in TOOL_SKILLS:
        raise ValueError(f"unknown tool skill {skill!r}; known: {TOOL_SKILLS}")
    T0 = obj.T_world_obj
    lo, hi = _bounds(obj)
    centre = (lo + hi) / 2
    start = T0.copy()
    start[2, 3] += SKILL_HEIGHT_M
    if skill == "sweep":
        start[2, 3] = T0[2, 3] + (table_top_z_m + 0.02 - lo[2]) + 0.0
        start[2, 3] = max(start[2, 3], T0[2, 3] + 0.02)
    skill_poses = _skill_poses(skill, start, centre + (start[:3, 3] - T0[:3, 3]), dt_s)
    pre = _line(T0, np.array([T0[0, 3], T0[1, 3], T0[2, 3] + 0.05]), dt_s)
    pre += _line(pre[-1], start[:3, 3], dt_s)[1:]
    end = skill_poses[-1]
    post = _line(end, np.array([T0[0, 3], T0[1, 3], max(end[2, 3], T0[2, 3] + 0.05)]), dt_s)
    post += _line(post[-1], T0[:3, 3] + np.array([0.0, 0.0, RELEASE_HEIGHT_M]), dt_s)[1:]
    poses = pre + list(skill_poses[1:]) + post[1:]
    a = len(pre) - 1
    b = a + len(skill_poses)
    return ToolProblem(skill, np.array(poses), dt_s, (a, b))


def held_path_obstacles(model, object_name: str, T_world_obj_traj: np.ndarray) -> dict[str, int]:
    """The obstacles the held object itself comes closer to than the planner's carried clearance
    (`PlanningModel.carried_clearance_m`) along its trajectory (T, 4, 4), with the number of poses
    at which it does; what it rests on where it is picked up and put down (`resting_on`) is left
    out, as the planner allows touching it. Any name here makes the problem infeasible whatever the
    grasp: the planner keeps the carried object that far from everything else on every pose."""
    rests = model.resting_on(object_name, T_world_obj_traj)
    hits: dict[str, int] = {}
    for T in T_world_obj_traj:
        for name in model.touching_obstacles(object_name, T, model.carried_clearance_m) - rests:
            hits[name] = hits.get(name, 0) + 1
    return hits


def _line(T_from: np.ndarray, p_to: np.ndarray, dt_s: float) -> list[np.ndarray]:
    """Poses from T_from to position p_to (same orientation), TOOL_CARRY_SPEED_M_S apart per dt."""
    d = float(np.linalg.norm(p_to - T_from[:3, 3]))
    n = max(1, int(math.ceil(d / (TOOL_CARRY_SPEED_M_S * dt_s))))
    out = []
    for i in range(n + 1):
        T = T_from.copy()
        T[:3, 3] = T_from[:3, 3] + (p_to - T_from[:3, 3]) * (i / n)
        out.append(T)
    return out


def _smooth(u: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 - np.cos(np.pi * np.clip(u, 0.0, 1.0)))


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _skill_poses(skill: str, T_start: np.ndarray, pivot: np.ndarray, dt_s: float) -> np.ndarray:
    """The binding part: (N, 4, 4) poses from T_start, rotations about `pivot` (world)."""
    def at(offset: np.ndarray, R: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = R @ T_start[:3, :3]
        T[:3, 3] = pivot + R @ (T_start[:3, 3] - pivot) + offset
        return T

    if skill == "pour":
        t = np.arange(0.0, 3.0 + 1e-9, dt_s)
        u = np.where(t < 1.2, _smooth(t / 1.2), np.where(t < 1.8, 1.0, 1.0 - _smooth((t - 1.8) / 1.2)))
        return np.array([at(np.zeros(3), _rot("x", math.radians(90.0) * k)) for k in u])
    if skill == "sweep":
        t = np.arange(0.0, 2.0 + 1e-9, dt_s)
        u = np.where(t < 1.0, _smooth(t / 1.0), 1.0 - _smooth((t - 1.0) / 1.0))
        return np.array([at(np.array([0.0, 0.25 * k, 0.0]), np.eye(3)) for k in u])
    if skill == "hammer":
        t = np.arange(0.0, 1.15 + 0.3 + 1e-9, dt_s)
        wind = _smooth(t / 0.8)
        strike = _smooth((t - 0.8) / 0.35)
        out = []
        for w, s in zip(wind, strike):
            k = w * (1.0 - s)
            out.append(at(np.array([0.0, 0.0, 0.06 * k - 0.06 * s]), _rot("y", -math.radians(40.0) * k)))
        return np.array(out)
    t = np.arange(0.0, 2.0 + 1e-9, dt_s)  # wok toss
    env = np.sin(np.pi * t / 2.0) ** 2
    phase = np.sin(2 * np.pi * 1.0 * t)
    return np.array([at(np.array([0.04 * e * p, 0.0, 0.0]), _rot("y", math.radians(12.0) * e * p)) for e, p in zip(env, phase)])
