"""The actions stage's entry: from a grounding result to the object trajectory, a transfer in pick
mode or the retrieved, aligned atomic action in tool mode, or a `NoTrajectory` saying what is missing.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from zerodex.actions.action import AtomicAction
from zerodex.actions.alignment import Reach, align_action
from zerodex.actions.errors import ActionNotFoundError
from zerodex.actions.store import ActionStore
from zerodex.actions.tool_use import tool_use_trajectory
from zerodex.actions.trajectory import NoTrajectory, ObjectTrajectory
from zerodex.actions.transfer import (CONTAINER_RELEASE_HEIGHT_M, RELEASE_HEIGHT_M, TRANSFER_DT_S, TRANSFER_SPEED_M_S,
                                     object_bounds_world, outline_meets_box, obstacles_under_path, transfer_trajectory)
from zerodex.grounding.grounder import GroundingResult
from zerodex.known_objects import KnownObject

#: Labels of the plan steps whose points can end a tool's skill (the terminal point).
TERMINAL_LABELS = ("WAYPOINT", "APPLY_ACTION")
#: Skills whose tool must stay clear of the object under the grounded point, and by how much (m):
#: a pour's spout goes over the cup's rim, not into it. The grounded point (the opening's centre)
#: is raised to that object's top plus this clearance. Skills that touch their target (sweep,
#: hammer) are not listed.
CLEAR_ABOVE_TARGET_M = {"pour": 0.03}
#: Skills whose tool touches what it works on, and whether it also runs along the support (a broom
#: over the table): the tool may touch the known objects within `TARGET_REACH_M` of the apply or
#: terminal point (the peg, the debris, the pan), and with True the table too and the movable
#: objects its outline passes over in the skill (`swept_objects`: every piece of debris in the
#: sweep's way, the pan it ends at) (`ObjectTrajectory.tool_contacts`).
CONTACT_SKILLS = {"sweep": True, "hammer": False}
#: How near (m) the apply or terminal point a known object's bounds must come to be a skill's target.
TARGET_REACH_M = 0.03
#: A placement point this far (m) under the top of the known object around it lies inside a
#: container (a bin's, a basket's or a bowl's opening, 5 cm deep or more): the object is dropped
#: from `CONTAINER_RELEASE_HEIGHT_M`. A plate's dish (1.6 to 2.5 cm, and a grounded point a few
#: millimetres under its floor) is no container: what is put on a plate is set down 3 cm above its
#: rim (at 2 cm, a mug on cluttered tuning seed 100 fell 10 cm onto the plate and toppled off it).
INSIDE_CONTAINER_M = 0.035


def object_trajectory(
    grounding: GroundingResult,
    known_objects: Sequence[KnownObject],
    store: ActionStore | None = None,
    *,
    speed_m_s: float = TRANSFER_SPEED_M_S,
    dt_s: float = TRANSFER_DT_S,
    base_world: np.ndarray | None = None,
) -> ObjectTrajectory | NoTrajectory:
    """The object trajectory for `grounding` (points: refined where refinement ran, else lifted).

    Pick mode: `transfer_trajectory` of the manipulated object to the first WAYPOINT point (the
    object's bottom centre there, as refinement places it), released at the end.
    Tool mode: the action retrieved by the plan's recipe (a skill category of the store), else
    the store's action for the tool's category; aligned with the first APPLY_ACTION point as the
    apply point and the next WAYPOINT / APPLY_ACTION point after it, if any, as the terminal
    point (one point: the action's single-anchor rule); the tool is held through the skill and
    then put back where it lay and released, whether the plan ends in RELEASE or HOLD: a motion
    plan ends with the hand open and away (`motion.plan_manipulation`), so a tool held at the
    skill's end would be let go there (a hammer above the peg, a kettle tilted over the cup, a wok
    in the air over the burner). `base_world` (3,): the arm's
    base; with it, a skill whose heading the points leave free is turned so that the grounded
    grasp point stays nearest the arm (`alignment.Reach`). The carry to the skill clears the objects
    under the tool's way there and back (`transfer.obstacles_under_path`), not every object on the table.
    Reasons of a NoTrajectory: "no_manipulated_object", "missing_point:WAYPOINT",
    "missing_point:APPLY_ACTION", "missing_point:terminal" (the action needs two points),
    "no_action:<recipe or tool category>", "unknown_mode:<mode>".
    """
    by_name = {o.name: o for o in known_objects}
    obj = by_name.get(grounding.manipulated_object or "")
    if obj is None:
        return NoTrajectory("no_manipulated_object", f"grounding names no known manipulated object (got {grounding.manipulated_object!r})")
    others = [o for o in known_objects if o.name != obj.name and not _is_table(o)]
    points = _points_in_plan_order(grounding)
    if grounding.mode == "pick":
        place = next((p for label, _, p in points if label == "WAYPOINT"), None)
        if place is None:
            return NoTrajectory("missing_point:WAYPOINT", "pick mode: the plan's WAYPOINT (placement) point was not grounded")
        place, taken_by = free_spot(place, obj, others)
        floor = release_floor_z(place, others)
        into = floor > float(place[2]) + INSIDE_CONTAINER_M  # the place lies inside a bin's or a basket's hull
        traj = transfer_trajectory(obj, place[:2], floor, others, speed_m_s, dt_s,
                                   CONTAINER_RELEASE_HEIGHT_M if into else RELEASE_HEIGHT_M)
        if taken_by:
            traj = replace(traj, notes=(*traj.notes, f"the grounded place in the container is taken by "
                                        f"{', '.join(taken_by)}: moved to the nearest free spot"))
        return traj
    if grounding.mode != "tool":
        return NoTrajectory(f"unknown_mode:{grounding.mode}", f"mode {grounding.mode!r} is neither pick nor tool")
    store = store or ActionStore.builtin()
    action = _retrieve(store, grounding.plan.recipe, obj.category)
    if isinstance(action, NoTrajectory):
        return action
    apply_i = next((i for i, (label, _, p) in enumerate(points) if label == "APPLY_ACTION"), None)
    if apply_i is None or points[apply_i][2] is None:
        return NoTrajectory("missing_point:APPLY_ACTION", "tool mode: the plan's APPLY_ACTION point was not grounded")
    X_app = points[apply_i][2]
    later = [(label, p) for label, _, p in points[apply_i + 1:] if label in TERMINAL_LABELS]
    X_term = later[0][1] if later else None
    if later and X_term is None:
        return NoTrajectory("missing_point:terminal", f"tool mode: the plan's terminal {later[0][0]} point was not grounded")
    if X_term is None and action.single_anchor is None:
        return NoTrajectory("missing_point:terminal", f"action {action.name!r} needs a terminal point after APPLY_ACTION; the plan has none")
    if CONTACT_SKILLS.get(action.category):
        # the demonstration's stroke runs along the support: its apply anchor lies on the table
        # top, while the grounded point is the targets' centre, a few millimetres above it (the
        # bristles would run that much higher, over the smallest debris)
        X_app = _onto_support(X_app, known_objects)
    clearance = CLEAR_ABOVE_TARGET_M.get(action.category)
    if clearance is not None:
        X_app = _above_objects(X_app, others, clearance)
        X_term = None if X_term is None else _above_objects(X_term, others, clearance)
    grasp = grounding.keypoint("GRASP")
    reach = None
    if base_world is not None and grasp is not None and grasp.point_world is not None:
        # a skill that must not touch its surroundings keeps clear of all but its targets while it turns
        avoid = () if action.category in CONTACT_SKILLS else tuple(
            object_bounds_world(o) for o in others
            if o.name not in skill_targets([X_app] + ([] if X_term is None else [X_term]), others))
        reach = Reach(np.asarray(grasp.point_world, dtype=np.float64), np.asarray(base_world, dtype=np.float64),
                      np.asarray(obj.mesh_obj.convex_hull.vertices, dtype=np.float64), avoid)
    aligned = align_action(action, X_app, X_term, obj.T_world_obj, reach)
    # the carry's height clears what lies under the tool's way to the skill and back, not the whole table
    start, skill = obj.T_world_obj, aligned.T_world_obj
    under = {o.name: o for o in obstacles_under_path(obj, start, skill[0], others)
             + obstacles_under_path(obj, skill[-1], start, others)}
    traj = tool_use_trajectory(action, X_app, X_term, obj, list(under.values()), put_down=not action.ends_held,
                               speed_m_s=speed_m_s, aligned=aligned)
    if action.category not in CONTACT_SKILLS:
        return traj
    contacts = skill_targets([X_app] + ([] if X_term is None else [X_term]), others)
    if CONTACT_SKILLS[action.category]:
        # a tool run along the support pushes what lies in its way: the debris the sweep is for,
        # the pan it ends at
        b0, b1 = traj.binding_range
        swept = swept_objects(obj, traj.T_world_obj[b0:b1], [o for o in others if not o.fixed])
        contacts += tuple(n for n in swept if n not in contacts)
        contacts += tuple(o.name for o in known_objects if _is_table(o) and o.name != obj.name)
    return replace(traj, tool_contacts=contacts)


def skill_targets(points_world: Sequence[np.ndarray], others: Sequence[KnownObject]) -> tuple[str, ...]:
    """Names of the known objects whose bounds come within `TARGET_REACH_M` of any of the points."""
    out = []
    for o in others:
        lo, hi = object_bounds_world(o)
        if any(np.all(p >= lo - TARGET_REACH_M) and np.all(p <= hi + TARGET_REACH_M) for p in points_world):
            out.append(o.name)
    return tuple(out)


def swept_objects(tool: KnownObject, T_world_tool_skill: np.ndarray, others: Sequence[KnownObject],
                  margin_m: float = 0.01) -> tuple[str, ...]:
    """Names of the objects whose bounds (grown by `margin_m`) the tool's outline seen from above
    meets at some pose of the skill (N, 4, 4) and whose top lies below the tool's highest point there."""
    hull = np.asarray(tool.mesh_obj.convex_hull.vertices, dtype=np.float64)
    world = hull @ T_world_tool_skill[:, :3, :3].transpose(0, 2, 1) + T_world_tool_skill[:, None, :3, 3]  # (N, V, 3)
    out = []
    for o in others:
        lo, hi = object_bounds_world(o)
        lo2, hi2 = lo[:2] - margin_m, hi[:2] + margin_m
        if any(P[:, 2].min() <= hi[2] + margin_m and outline_meets_box(P[:, :2], lo2, hi2) for P in world):
            out.append(o.name)
    return tuple(out)


#: The free spot's search: grid step (m), and how far (m) the placed object's outline keeps from
#: the objects already in the container and inside the container's floor; the height (m) above an
#: object's lowest point within which its vertices count as its floor.
FREE_SPOT_STEP_M = 0.01
FREE_SPOT_MARGIN_M = 0.01
FLOOR_BAND_M = 0.01
#: An object whose top lies at most this far above another's bottom is under that one (a stove
#: under the wok standing on it): it is not the container of a place grounded in the upper one.
STANDS_ON_M = 0.01


def free_spot(place_world: np.ndarray, obj: KnownObject, others: Sequence[KnownObject]
              ) -> tuple[np.ndarray, tuple[str, ...]]:
    """The placement point, moved within what it is put in or on when an object already there
    takes it, and the names of those objects (empty: unchanged).

    What it is put in or on is the known object with the largest outline seen from above that
    holds the point (a basket, not the box already in it on which the point was grounded; a
    plate), leaving out those under another one that holds the point (`STANDS_ON_M`: the stove
    under a wok, whose outline is the larger); the objects in it are the others whose outline's
    centre lies inside its outline. The placed object keeps its orientation (the transfer does), so
    its outline is its present one moved to the point. The spot taken is the nearest point of a grid
    round the grounded one (`FREE_SPOT_STEP_M`) where that outline, grown by `FREE_SPOT_MARGIN_M`,
    meets none of theirs and lies in the ellipse inscribed in the container's floor
    (`_floor_outline`: its handles do not count as room) shrunk by the object's half size and the
    margin, which keeps it inside a round bin as in a square basket. No such point: unchanged."""
    place = np.array(place_world, dtype=np.float64)
    bounds = {o.name: object_bounds_world(o) for o in others}
    holding = [o for o in others if _holds_xy(*bounds[o.name], place)]
    containers = [o for o in holding if not any(
        p is not o and bounds[o.name][1][2] <= bounds[p.name][0][2] + STANDS_ON_M for p in holding)]
    if not containers:
        return place, ()
    area = {o.name: float(np.prod(bounds[o.name][1][:2] - bounds[o.name][0][:2])) for o in containers}
    box = max(containers, key=lambda o: area[o.name])
    c_lo, c_hi = bounds[box.name]
    inside = [o for o in others
              if o.name != box.name and _holds_xy(c_lo, c_hi, 0.5 * (bounds[o.name][0] + bounds[o.name][1]))]
    o_lo, o_hi = object_bounds_world(obj)
    half = 0.5 * (o_hi[:2] - o_lo[:2]) + FREE_SPOT_MARGIN_M

    def taken(p: np.ndarray) -> list[str]:
        return [o.name for o in inside if np.all(p[:2] + half >= bounds[o.name][0][:2]) and
                np.all(p[:2] - half <= bounds[o.name][1][:2])]

    here = taken(place)
    if not here:
        return place, ()
    f_lo, f_hi = _floor_outline(box)  # not the handles' or the rim's: a basket's handles stick out
    centre, axes = 0.5 * (f_lo + f_hi), 0.5 * (f_hi - f_lo) - half
    if np.any(axes <= 0):
        return place, ()
    n = int(np.ceil(2.0 * float(np.max(c_hi[:2] - c_lo[:2])) / FREE_SPOT_STEP_M))
    k = np.arange(-n, n + 1) * FREE_SPOT_STEP_M
    grid = np.stack(np.meshgrid(k, k, indexing="ij"), axis=-1).reshape(-1, 2) + place[:2]  # steps from the place
    grid = grid[(((grid - centre) / axes) ** 2).sum(axis=1) <= 1.0]
    for xy in grid[np.argsort(np.linalg.norm(grid - place[:2], axis=1), kind="stable")]:
        p = np.array([xy[0], xy[1], place[2]])
        if not taken(p):
            return p, tuple(here)
    return place, ()


def _floor_outline(obj: KnownObject) -> tuple[np.ndarray, np.ndarray]:
    """(2,) lowest and highest xy corners of the part of `obj` within FLOOR_BAND_M of its bottom,
    world frame: a container's floor, which its handles and a flared rim stand out of."""
    v = obj.mesh_world().vertices
    low = v[v[:, 2] <= v[:, 2].min() + FLOOR_BAND_M]
    return low[:, :2].min(axis=0), low[:, :2].max(axis=0)


def release_floor_z(place_world: np.ndarray, others: Sequence[KnownObject]) -> float:
    """The height the placed object's lowest point is released above: the grounded placement
    point's, or the top of any known object under it when that is higher: the object is released
    above a bin's or a bowl's rim and falls in, rather than being lowered past a rim the fingers
    would meet (the planner's hulls of a bin's pieces, in groups, still close part of its inside)."""
    return max([float(place_world[2]), *_tops_under(place_world, others)])


def _above_objects(point_world: np.ndarray, others: Sequence[KnownObject], clearance_m: float) -> np.ndarray:
    """`point_world` raised to `clearance_m` above the top of any known object under it."""
    out = np.array(point_world, dtype=np.float64)
    tops = _tops_under(out, others)
    if tops:
        out[2] = max(out[2], max(tops) + clearance_m)
    return out


def _onto_support(point_world: np.ndarray, known_objects: Sequence[KnownObject]) -> np.ndarray:
    """`point_world` moved down (or up) onto the top of the table under it; unchanged when no
    table lies under it."""
    out = np.array(point_world, dtype=np.float64)
    tops = _tops_under(out, [o for o in known_objects if _is_table(o)])
    if tops:
        out[2] = max(tops)
    return out


def _tops_under(point_world: np.ndarray, objects: Sequence[KnownObject]) -> list[float]:
    """The top heights of the objects whose bounds seen from above hold the point's xy."""
    return [float(hi[2]) for lo, hi in (object_bounds_world(o) for o in objects) if _holds_xy(lo, hi, point_world)]


def _holds_xy(lo: np.ndarray, hi: np.ndarray, point: np.ndarray) -> bool:
    """Whether the box `lo`..`hi` seen from above holds the point's xy."""
    return bool(lo[0] <= point[0] <= hi[0] and lo[1] <= point[1] <= hi[1])


def _retrieve(store: ActionStore, recipe: str | None, tool_category: str) -> AtomicAction | NoTrajectory:
    if recipe:
        try:
            return store.retrieve(recipe, tool_category)
        except ActionNotFoundError:
            pass
    action = store.for_tool(tool_category)
    if action is not None:
        return action
    wanted = recipe or tool_category
    return NoTrajectory(f"no_action:{wanted}", f"no action for recipe {recipe!r} or tool category {tool_category!r}; store has {', '.join(store.categories()) or 'none'}")


def _points_in_plan_order(grounding: GroundingResult) -> list[tuple[str, int, np.ndarray | None]]:
    """(label, step index, point or None) of every step keypoint, in plan order."""
    out = []
    for k in sorted(grounding.keypoints, key=lambda k: k.target.step_index):
        if k.target.label in ("APPLY_ACTION", "WAYPOINT"):
            p = grounding.refined_point(k.target.name)
            out.append((k.target.label, k.target.step_index, None if p is None else np.asarray(p, dtype=float)))
    return out


def _is_table(obj: KnownObject) -> bool:
    return obj.category == "table" or obj.name == "table"
