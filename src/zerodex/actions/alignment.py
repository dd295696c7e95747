"""Alignment of an atomic action onto a scene: the stored tool trajectory placed rigidly so that
its anchors land on the lifted apply point and terminal point, up kept, turned about it only.

The stored poses are relative to the tool's frame at the start of the skill. That frame is first
levelled: given the demonstration's up direction in the tool frame (`AtomicAction.up_tool`), the
tool's present orientation is turned by the smallest rotation that makes it stand as it stood at
the demonstration's start (no turn at all when it already does). Then the levelled trajectory is
placed with `geometry.align_two_anchors(..., yaw_only=True)`: Xs exactly on the apply point, the
horizontal direction Xs->Xe onto apply->terminal, nothing scaled (the length mismatch is
reported). With one scene point, or anchors whose direction is vertical, the yaw is free: by
default the tool's present heading (the skill is done the way the tool now points); given where the
hand holds the tool and where the arm stands (`reach`), the heading that keeps the held point
nearest the arm's base over the skill, so that a kettle poured with its handle on the far side is
turned round first instead of being held out of reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.actions.action import AtomicAction
from zerodex.actions.errors import ActionError
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import AnchorAlignment, align_two_anchors, rigid_transform

UP_WORLD = np.array([0.0, 0.0, 1.0])
#: Headings tried for a free yaw (every 5 degrees).
HEADING_STEPS = 72


@dataclass(frozen=True)
class Reach:
    """Where the tool is held and where the arm stands, for choosing a free heading.

    held_point_world: (3,) the point the hand holds (the grounded grasp point), with the tool at its
    present pose; base_world: (3,) the arm's base.
    """

    held_point_world: np.ndarray
    base_world: np.ndarray


@dataclass(frozen=True, eq=False)
class AlignedAction:
    """An atomic action placed in the world.

    T_world_obj: (N, 4, 4) the tool's poses along the skill, at the action's rate (dt_s).
    anchors_world: (2, 3) where Xs and Xe land.
    mode: "two_anchor" or "single_anchor_start" / "single_anchor_end" (which anchor the one
        scene point took).
    alignment: the two-anchor result (lengths, mismatch, end error, degenerate), None for a
        single anchor. length_mismatch_m / end_error_m: copied from it (None for a single anchor).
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

    @property
    def length_mismatch_m(self) -> float | None:
        return None if self.alignment is None else self.alignment.length_mismatch_m

    @property
    def end_error_m(self) -> float | None:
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
    vertical anchor direction), the heading about the vertical through the anchor that minimises the
    mean horizontal distance from the arm's base to the held point over the skill (`HEADING_STEPS`
    headings; ties keep the present one).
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
    return AlignedAction(
        action=action,
        T_world_obj=T_world_obj,
        dt_s=action.dt_s,
        anchors_world=anchors,
        mode=mode,
        alignment=alignment,
        T_world_levelled=T_world_lev,
        notes=tuple(notes),
    )


def _free_heading(action: AtomicAction, T_world_lev: np.ndarray, pivot_world: np.ndarray, R_lev_tool: np.ndarray,
                  T_world_tool_now: np.ndarray, reach: Reach | None) -> tuple[np.ndarray, str]:
    """`T_world_lev` turned about the vertical through `pivot_world` to the heading `reach` prefers
    (unchanged without one), and a note saying which heading was taken."""
    if reach is None:
        return T_world_lev, "the tool's present heading kept"
    held_tool = np.linalg.inv(T_world_tool_now) @ np.append(_point(reach.held_point_world, "held_point_world"), 1.0)
    base = _point(reach.base_world, "base_world")
    T_lev_start = np.eye(4)
    T_lev_start[:3, :3] = R_lev_tool
    # the held point along the skill in the levelled frame placed by T_world_lev
    held_world = (T_world_lev @ T_lev_start @ action.poses @ held_tool)[:, :3]
    rel = held_world - pivot_world
    best_cost, best_yaw = np.inf, 0.0
    for yaw in np.arange(HEADING_STEPS) * (2.0 * np.pi / HEADING_STEPS):
        c, s = np.cos(yaw), np.sin(yaw)
        xy = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], axis=1) + pivot_world[:2]
        cost = float(np.mean(np.linalg.norm(xy - base[:2], axis=1)))
        if cost < best_cost - 1e-9:
            best_cost, best_yaw = cost, yaw
    if best_yaw == 0.0:
        return T_world_lev, "the tool's present heading kept (it keeps the held point nearest the arm)"
    c, s = np.cos(best_yaw), np.sin(best_yaw)
    turn = np.eye(4)
    turn[:2, :2] = [[c, -s], [s, c]]
    turn[:3, 3] = pivot_world - turn[:3, :3] @ pivot_world
    degrees = np.degrees(best_yaw)
    return turn @ T_world_lev, (f"the heading turned by {degrees if degrees <= 180 else degrees - 360:.0f} deg about the vertical "
                                f"to keep the held point nearest the arm ({best_cost:.2f} m on average)")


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
