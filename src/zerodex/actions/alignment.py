"""Alignment of an atomic action onto a scene: the stored tool trajectory placed rigidly so that
its anchors land on the lifted apply point and terminal point, up kept, turned about it only.

The stored poses are relative to the tool's frame at the start of the skill. That frame is first
levelled: given the demonstration's up direction in the tool frame (`AtomicAction.up_tool`), the
tool's present orientation is turned by the smallest rotation that makes it stand as it stood at
the demonstration's start (no turn at all when it already does). Then the levelled trajectory is
placed with `geometry.align_two_anchors(..., yaw_only=True)`: Xs exactly on the apply point, the
horizontal direction Xs->Xe onto apply->terminal, nothing scaled (the length mismatch is
reported), except for an action marked `stretch` (a sweep): the part of it beyond the apply point
is stretched along that direction so that Xe lands on the terminal point (`STRETCH_RANGE`). With
one scene point, or anchors whose direction is vertical, the yaw is free: by default the tool's
present heading (the skill is done the way the tool now points); given where the hand holds the
tool and where the arm stands (`reach`), the least turn from it that keeps the held point within
the arm's comfortable reach and the tool clear of the robot's base over the skill, so that a kettle
poured with its handle on the far side is turned round first instead of being held out of reach,
and a broom is not swept into the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.actions.action import AtomicAction
from zerodex.actions.errors import ActionError
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import AnchorAlignment, align_two_anchors, rigid_transform
from zerodex.known_objects import hull_halfspaces

UP_WORLD = np.array([0.0, 0.0, 1.0])
#: Headings tried for a free yaw (every 5 degrees).
HEADING_STEPS = 72
#: A free heading is taken as the tool lies when, over the skill, the held point stays within this
#: horizontal distance (m) of the arm's base and the tool keeps `BASE_KEEPOUT_M` from the base's
#: vertical axis; else the least turn that keeps both. The xArm7's wrist centre reaches 0.65 m from
#: its shoulder and the palm lies up to 0.16 m beyond it, so 0.55 m leaves the wrist room to turn.
REACH_COMFORT_M = 0.55
#: The robot's base and its first links stand within this radius (m) of the base's axis.
BASE_KEEPOUT_M = 0.2
#: The least and the largest factor a stretched action's part beyond the apply point is scaled by
#: along the anchors' direction; a scene farther off than that keeps the bound's length and
#: reports the rest as its end error.
STRETCH_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class Reach:
    """Where the tool is held and where the arm stands, for choosing a free heading.

    held_point_world: (3,) the point the hand holds (the grounded grasp point), with the tool at its
    present pose; base_world: (3,) the arm's base; tool_points_obj: (V, 3) points of the tool in its
    own frame (its hull's vertices) that must keep `BASE_KEEPOUT_M` from the base (None: not checked);
    obstacles_world: ((3,) lowest, (3,) highest corner) boxes of the objects the tool must not run
    into during the skill (a bottle beside the cup a kettle pours into; checked with tool_points_obj).
    """

    held_point_world: np.ndarray
    base_world: np.ndarray
    tool_points_obj: np.ndarray | None = None
    obstacles_world: tuple[tuple[np.ndarray, np.ndarray], ...] = ()


@dataclass(frozen=True, eq=False)
class AlignedAction:
    """An atomic action placed in the world.

    T_world_obj: (N, 4, 4) the tool's poses along the skill, at the action's rate (dt_s).
    anchors_world: (2, 3) where Xs and Xe land.
    mode: "two_anchor" or "single_anchor_start" / "single_anchor_end" (which anchor the one
        scene point took).
    alignment: the two-anchor result (lengths, mismatch, end error, degenerate), None for a
        single anchor. length_mismatch_m: copied from it (None for a single anchor); end_error_m:
        how far Xe lands from the terminal point, after the stretch when there is one.
    stretch_ratio: the factor the part beyond the apply point was scaled by along the anchors'
        horizontal direction (1.0: placed rigidly).
    T_world_levelled: the placement of the levelled start frame (yaw and translation only).
    notes: in words, what was assumed (a vertical anchor direction, a single anchor).
    """

    action: AtomicAction
    T_world_obj: np.ndarray
    dt_s: float
    anchors_world: np.ndarray
    mode: str
    alignment: AnchorAlignment | None
    T_world_levelled: np.ndarray
    notes: tuple[str, ...] = ()
    stretch_ratio: float = 1.0
    stretched_end_error_m: float | None = None

    @property
    def length_mismatch_m(self) -> float | None:
        return None if self.alignment is None else self.alignment.length_mismatch_m

    @property
    def end_error_m(self) -> float | None:
        if self.stretched_end_error_m is not None:
            return self.stretched_end_error_m
        return None if self.alignment is None else self.alignment.end_error_m


def align_action(
    action: AtomicAction,
    X_app_world: np.ndarray,
    X_term_world: np.ndarray | None,
    T_world_tool_now: np.ndarray,
    reach: Reach | None = None,
) -> AlignedAction:
    """Place `action` in the world (module docstring): Xs on `X_app_world`, Xs->Xe turned about
    the vertical towards `X_term_world`, the tool standing as in the demonstration.

    `X_term_world` None: only one scene point; it takes the anchor `action.single_anchor` names
    (ActionError when the action needs two). ActionError for non-finite points, coincident
    anchors or a tool pose that is not rigid. `reach`: when the yaw is free (one scene point, or a
    vertical anchor direction), the heading about the vertical through the anchor chosen by
    `_free_heading` (the least turn that keeps the held point within reach and the tool clear of
    the base).
    """
    X_app = _point(X_app_world, "X_app_world")
    X_term = None if X_term_world is None else _point(X_term_world, "X_term_world")
    try:
        T_now = rigid_transform(T_world_tool_now, "T_world_tool_now")
    except GeometryError as exc:
        raise ActionError(f"align {action.name}: {exc}") from None
    R_lev_tool = levelling_rotation(T_now[:3, :3], action.up_tool)
    Xs_lev, Xe_lev = R_lev_tool @ action.Xs, R_lev_tool @ action.Xe
    notes: list[str] = []
    alignment = None
    if X_term is not None:
        try:
            alignment = align_two_anchors(Xs_lev, Xe_lev, X_app, X_term, up=UP_WORLD, yaw_only=True)
        except GeometryError as exc:
            raise ActionError(f"align {action.name}: {exc}") from None
        T_world_lev = alignment.T_scene_stored
        mode = "two_anchor"
        if alignment.degenerate:
            T_world_lev, note = _free_heading(action, T_world_lev, X_app, R_lev_tool, T_now, reach)
            notes.append("anchor direction vertical: yaw not fixed by the anchors, " + note)
    else:
        if action.single_anchor is None:
            raise ActionError(f"align {action.name}: the action needs an apply and a terminal point, got only the apply point")
        anchor = Xs_lev if action.single_anchor == "start" else Xe_lev
        T_world_lev = np.eye(4)
        T_world_lev[:3, 3] = X_app - anchor
        mode = f"single_anchor_{action.single_anchor}"
        T_world_lev, note = _free_heading(action, T_world_lev, X_app, R_lev_tool, T_now, reach)
        notes.append(f"one scene point: it takes {'Xs' if action.single_anchor == 'start' else 'Xe'}, {note}")
    T_lev_start = np.eye(4)
    T_lev_start[:3, :3] = R_lev_tool
    T_world_start = T_world_lev @ T_lev_start
    T_world_obj = T_world_start[None] @ action.poses
    anchors = np.stack([Xs_lev, Xe_lev]) @ T_world_lev[:3, :3].T + T_world_lev[:3, 3]
    ratio, stretched_error = 1.0, None
    if action.stretch and alignment is not None and not alignment.degenerate:
        T_world_obj, anchors, ratio = stretch_beyond(T_world_obj, anchors, X_term)
        stretched_error = float(np.linalg.norm(anchors[1] - X_term))
        notes.append(f"stretched by {ratio:.2f} beyond the apply point to end on the terminal point")
    return AlignedAction(
        action=action,
        T_world_obj=T_world_obj,
        dt_s=action.dt_s,
        anchors_world=anchors,
        mode=mode,
        alignment=alignment,
        T_world_levelled=T_world_lev,
        notes=tuple(notes),
        stretch_ratio=ratio,
        stretched_end_error_m=stretched_error,
    )


def stretch_beyond(T_world_obj: np.ndarray, anchors_world: np.ndarray,
                   X_term_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The placed skill (N, 4, 4) and its anchors (2, 3) with the part beyond the apply point
    stretched: along the horizontal unit direction d from anchors[0] (the apply point) to the
    terminal point, each pose's origin (and the end anchor) at u = (p - anchors[0]) . d > 0 moves
    to u * ratio, ratio = (terminal - apply) . d / (anchors[1] - apply) . d clipped to
    `STRETCH_RANGE`; what lies behind the apply point (a sweep's run-up), across d and in height
    is kept, and so are the orientations and the timing. The ratio is the third value."""
    start = np.asarray(anchors_world[0], dtype=np.float64)
    d = np.asarray(X_term_world, dtype=np.float64) - start
    d[2] = 0.0
    scene = float(np.linalg.norm(d))
    stored = float((np.asarray(anchors_world[1]) - start)[:2] @ (d[:2] / scene)) if scene > 1e-9 else 0.0
    if scene <= 1e-9 or stored <= 1e-9:
        return T_world_obj, np.asarray(anchors_world, dtype=np.float64), 1.0
    d /= scene
    ratio = float(np.clip(scene / stored, *STRETCH_RANGE))

    def moved(p: np.ndarray) -> np.ndarray:
        u = (p - start) @ d
        return p + np.maximum(u, 0.0)[..., None] * (ratio - 1.0) * d

    out = np.array(T_world_obj, dtype=np.float64)
    out[:, :3, 3] = moved(out[:, :3, 3])
    anchors = np.array(anchors_world, dtype=np.float64)
    anchors[1] = moved(anchors[1])
    return out, anchors, ratio


def _free_heading(action: AtomicAction, T_world_lev: np.ndarray, pivot_world: np.ndarray, R_lev_tool: np.ndarray,
                  T_world_tool_now: np.ndarray, reach: Reach | None) -> tuple[np.ndarray, str]:
    """`T_world_lev` turned about the vertical through `pivot_world` to the heading `reach` prefers
    (unchanged without one), and a note saying which heading was taken.

    Each of `HEADING_STEPS` headings is judged over the skill: the held point's largest horizontal
    distance from the base (within `REACH_COMFORT_M`?), the tool's least horizontal distance
    from the base (beyond `BASE_KEEPOUT_M`?) and whether the tool meets one of the obstacles
    (`reach.obstacles_world`). The least turn from the present heading that keeps all three is
    taken; when none does, the one that misses them by the least (metres plus the share of poses
    in an obstacle). (Bringing the held point
    as near the base as it goes, the earlier rule, swept a broom into the robot's base.)"""
    if reach is None:
        return T_world_lev, "the tool's present heading kept"
    held_tool = np.linalg.inv(T_world_tool_now) @ np.append(_point(reach.held_point_world, "held_point_world"), 1.0)
    base = _point(reach.base_world, "base_world")
    T_lev_start = np.eye(4)
    T_lev_start[:3, :3] = R_lev_tool
    placed = T_world_lev @ T_lev_start @ action.poses  # (N, 4, 4) the skill at the present heading
    rel_held = (placed @ held_tool)[:, :2] - pivot_world[:2]  # (N, 2)
    if reach.tool_points_obj is not None and len(reach.tool_points_obj):
        pts = np.asarray(reach.tool_points_obj, dtype=np.float64)
        world = pts @ placed[:, :3, :3].transpose(0, 2, 1) + placed[:, None, :3, 3]  # (N, V, 3)
        rel_tool = world[:, :, :2].reshape(-1, 2) - pivot_world[:2]
    else:
        rel_tool = np.zeros((0, 2))
    yaws = np.arange(HEADING_STEPS) * (2.0 * np.pi / HEADING_STEPS)
    far, near, mean = np.zeros(HEADING_STEPS), np.full(HEADING_STEPS, np.inf), np.zeros(HEADING_STEPS)
    for i, yaw in enumerate(yaws):
        R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        d_held = np.linalg.norm(rel_held @ R.T + pivot_world[:2] - base[:2], axis=1)
        far[i], mean[i] = d_held.max(), d_held.mean()
        if len(rel_tool):
            near[i] = np.linalg.norm(rel_tool @ R.T + pivot_world[:2] - base[:2], axis=1).min()
    miss = np.maximum(far - REACH_COMFORT_M, 0.0) + np.maximum(BASE_KEEPOUT_M - near, 0.0)
    turn = np.abs((yaws + np.pi) % (2.0 * np.pi) - np.pi)
    # least miss, then least turn, then nearest; the obstacles checked lazily in that order
    best = None
    for i in np.lexsort((mean, turn, np.round(miss, 6))):
        if miss[i] > 0.0:
            break
        if _obstacle_hits(reach, placed, pivot_world, yaws[i:i + 1])[0] == 0.0:
            best = int(i)
            break
    if best is None:
        miss = miss + _obstacle_hits(reach, placed, pivot_world, yaws)
        best = int(np.lexsort((mean, turn, np.round(miss, 6)))[0])
    best_yaw = float(yaws[best])
    how = (f"the held point within {far[best]:.2f} m of the arm's base" if miss[best] == 0.0 else
           f"the heading nearest the arm's reach (the held point up to {far[best]:.2f} m from the base, the tool "
           f"{near[best]:.2f} m from it)")
    if best_yaw == 0.0:
        return T_world_lev, f"the tool's present heading kept ({how})"
    c, s = np.cos(best_yaw), np.sin(best_yaw)
    turn_T = np.eye(4)
    turn_T[:2, :2] = [[c, -s], [s, c]]
    turn_T[:3, 3] = pivot_world - turn_T[:3, :3] @ pivot_world
    degrees = np.degrees(best_yaw)
    return turn_T @ T_world_lev, f"the heading turned by {degrees if degrees <= 180 else degrees - 360:.0f} deg about the vertical ({how})"


def _obstacle_hits(reach: Reach, placed: np.ndarray, pivot_world: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """(len(yaws),) for each heading, the share of the skill's poses (every `OBSTACLE_POSE_STRIDE`th)
    at which the tool's hull meets one of `reach.obstacles_world` (grown by `OBSTACLE_MARGIN_M`):
    a hull vertex inside a box, or a box's corner, edge midpoint, face centre or centre inside the hull."""
    out = np.zeros(len(yaws))
    if not reach.obstacles_world or reach.tool_points_obj is None or len(reach.tool_points_obj) < 4:
        return out
    import trimesh

    hull = trimesh.Trimesh(np.asarray(reach.tool_points_obj, dtype=np.float64)).convex_hull
    planes = hull_halfspaces(hull)
    normals, offsets = planes[:, :3], planes[:, 3]
    verts = np.asarray(hull.vertices)
    grid = np.array([[a, b, c] for a in (0.0, 0.5, 1.0) for b in (0.0, 0.5, 1.0) for c in (0.0, 0.5, 1.0)])
    boxes = [(np.asarray(lo) - OBSTACLE_MARGIN_M, np.asarray(hi) + OBSTACLE_MARGIN_M) for lo, hi in reach.obstacles_world]
    box_pts = np.concatenate([lo + grid * (hi - lo) for lo, hi in boxes])  # (27 B, 3)
    poses = placed[::OBSTACLE_POSE_STRIDE]
    for i, yaw in enumerate(yaws):
        c, s = np.cos(yaw), np.sin(yaw)
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        R = turn @ poses[:, :3, :3]  # (P, 3, 3)
        t = (poses[:, :3, 3] - pivot_world) @ turn.T + pivot_world  # (P, 3)
        tool_w = verts @ R.transpose(0, 2, 1) + t[:, None, :]  # (P, V, 3)
        hit = np.zeros(len(poses), dtype=bool)
        for lo, hi in boxes:
            hit |= np.any(np.all((tool_w >= lo) & (tool_w <= hi), axis=2), axis=1)
        local = np.einsum("pji,pkj->pki", R, box_pts[None] - t[:, None, :])  # box points in the tool frame
        hit |= np.any(np.all(local @ normals.T <= offsets, axis=2), axis=1)
        out[i] = hit.mean()
    return out


OBSTACLE_POSE_STRIDE = 3
OBSTACLE_MARGIN_M = 0.01


def levelling_rotation(R_world_tool: np.ndarray, up_tool: np.ndarray) -> np.ndarray:
    """(3, 3) R_lev_tool: the tool's present orientation turned by the least rotation that puts
    its `up_tool` axis on world up (the identity turn when it is there already)."""
    u = np.asarray(R_world_tool, dtype=np.float64) @ np.asarray(up_tool, dtype=np.float64)
    u = u / np.linalg.norm(u)
    axis = np.cross(u, UP_WORLD)
    s, c = float(np.linalg.norm(axis)), float(u @ UP_WORLD)
    if s < 1e-12:
        if c > 0:
            A = np.eye(3)
        else:  # upside down: half a turn about world x
            A = np.diag([1.0, -1.0, -1.0])
    else:
        k = axis / s
        K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        angle = float(np.arctan2(s, c))
        A = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
    return A @ np.asarray(R_world_tool, dtype=np.float64)


def _point(v: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ActionError(f"align: {name} must be a finite 3-vector, got {np.asarray(v).tolist()}")
    return arr
