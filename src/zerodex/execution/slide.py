"""Drag a flat object along the table under the fingertips, on any `Env`, until it overhangs an edge.

`slide_object(env, name, direction, distance)` plans one press-and-drag (`motion.press_slide`:
the press as a grasp, the drag as the object's trajectory, planned by `plan_manipulation` with the
fingertips let go on the table) from the environment's known objects and executes it.
`slide_to_edge(env, name)` closes the loop: it re-estimates the object (`env.known_objects()`, then
settled on the table as the task pipeline does), and while the estimate overhangs the table's
nearest long edge by less than `overhang_m - EDGE_TOLERANCE_M`, plans the shortest drag to that
edge the arm can do and executes it, at most `rounds` times. The drag lags the hand by about a
tenth (the fingertips slip on the object), which the next round makes up. A drag that stops
part-way (the press lost) is followed by `execution.recovery.recover_after`: the hand opened, lifted and
taken home, so that the next plan starts there and not with the fingertips on the table.

Everything here is what a real robot knows (known objects, its state, what `execute` reports);
simulator truth is the caller's (`zerodex motion slide` reports it as such).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from zerodex.execution.errors import ExecutionError
from zerodex.execution.recovery import recover_after
from zerodex.execution.support import settle_on_supports
from zerodex.known_objects import KnownObject

#: The loop stops when the estimate overhangs the edge by at least the asked overhang less this (m).
EDGE_TOLERANCE_M = 0.005
#: Drags planned at most per edge and round, shortest first (the nearer edge's first, the other's
#: when the planner refuses them all; after a drag only that edge's); rounds at most.
EDGE_TRIES = 8
EDGE_ROUNDS = 3


@dataclass(frozen=True)
class SlideAttempt:
    """One planned (or refused) drag: its horizontal direction (2,) and distance (m), why the
    planner refused it (None: planned), the execution's report when it ran, and how far past the
    edge the object's estimate lay before it (m; None for a drag not aimed at an edge)."""

    direction: tuple[float, float]
    distance_m: float
    refused: str | None
    execution: Any = None
    past_edge_before_m: float | None = None
    recovery: Any = None
    """After a drag that stopped part-way: the `execution.recovery.Recovery` that took the robot
    home (or says why it could not); None after a drag that ran to its end or was refused."""

    def to_json(self) -> dict[str, Any]:
        ex = self.execution
        doc = {"direction": list(self.direction), "distance_m": self.distance_m, "refused": self.refused,
               "past_edge_before_m": self.past_edge_before_m,
               "execution": None if ex is None else {"completed": ex.completed, "reason": ex.reason, "detail": ex.detail}}
        if self.recovery is not None:
            doc["recovery"] = self.recovery.to_json()
        return doc


@dataclass(frozen=True)
class SlideResult:
    """The drags tried, in order; `done`: the estimate ended where it was asked to (for
    `slide_to_edge`, overhanging the edge; for `slide_object`, the drag ran to its end);
    `past_edge_m`: the estimate's overhang at the end (None for `slide_object`); `edge_y_m`: the
    edge's y."""

    object_name: str
    attempts: tuple[SlideAttempt, ...]
    done: bool
    past_edge_m: float | None = None
    edge_y_m: float | None = None

    @property
    def executed(self) -> tuple[SlideAttempt, ...]:
        return tuple(a for a in self.attempts if a.execution is not None)

    def to_json(self) -> dict[str, Any]:
        return {"object": self.object_name, "done": self.done, "past_edge_m": self.past_edge_m, "edge_y_m": self.edge_y_m,
                "attempts": [a.to_json() for a in self.attempts]}


def slide_object(env: Any, name: str, direction: Sequence[float], distance_m: float,
                 fingers_world: Sequence[float] = (1.0, 0.0), seed: int = 0) -> SlideResult:
    """One press-and-drag of the known object `name` by `distance_m` along `direction` (x, y)."""
    known, target, table = _estimate(env, name)
    attempt = _drag(env, known, target, [(np.asarray(direction, dtype=np.float64)[:2], float(distance_m))],
                    fingers_world, seed)[-1]
    ran = attempt.execution is not None and attempt.execution.completed
    return SlideResult(name, (attempt,), ran)


def slide_to_edge(env: Any, name: str, fingers_world: Sequence[float] = (1.0, 0.0), overhang_m: float | None = None,
                  rounds: int = EDGE_ROUNDS, seed: int = 0, near_arm: bool = False) -> SlideResult:
    """Drag the known object `name` until its estimate overhangs one of the table's long edges by
    `overhang_m` (default `press_slide.EDGE_OVERHANG_M`), re-estimating it before every round.
    near_arm: the drags that end nearest the arm's base first (a pinch of the overhang from
    outside the table needs the arm's reach there), else the shortest."""
    from zerodex.motion.press_slide import EDGE_OVERHANG_M, edge_drags

    if rounds < 1:
        raise ExecutionError(f"slide_to_edge: rounds must be >= 1, got {rounds}")
    overhang = EDGE_OVERHANG_M if overhang_m is None else float(overhang_m)
    attempts: list[SlideAttempt] = []
    side: float | None = None
    past = edge_y = None
    for _ in range(rounds):
        known, target, table = _estimate(env, name)
        drags = edge_drags(target, table, overhang, toward_xy=env.T_world_base()[:2, 3] if near_arm else None)
        near = float(np.sign(drags[0][0][1])) if drags else -1.0
        # the nearer edge's shortest drags first, then the other edge's; after a drag, that edge's only
        by_side = [[d for d in drags if np.sign(d[0][1]) == sgn][:EDGE_TRIES] for sgn in (near, -near)]
        queue = by_side[0] + by_side[1] if side is None else [d for d in drags if np.sign(d[0][1]) == side][:EDGE_TRIES]
        edge_y, past = _past_edge(target, table, near if side is None else side)
        wanted = min(overhang, _width_across(target) / 3.0)
        if past >= wanted - EDGE_TOLERANCE_M:
            return SlideResult(name, tuple(attempts), True, past, edge_y)
        tried = _drag(env, known, target, queue, fingers_world, seed, past)
        attempts.extend(tried)
        if tried[-1].execution is None:  # the planner refused every drag: nothing moved
            return SlideResult(name, tuple(attempts), False, past, edge_y)
        side = float(np.sign(tried[-1].direction[1]))
    known, target, table = _estimate(env, name)
    edge_y, past = _past_edge(target, table, side if side is not None else -1.0)
    return SlideResult(name, tuple(attempts), past >= min(overhang, _width_across(target) / 3.0) - EDGE_TOLERANCE_M,
                       past, edge_y)


def _estimate(env: Any, name: str) -> tuple[tuple[KnownObject, ...], KnownObject, KnownObject]:
    known, _ = settle_on_supports(env.known_objects())
    target = next((k for k in known if k.name == name and not k.fixed), None)
    if target is None:
        raise ExecutionError(f"slide: no movable known object {name!r} (movable: "
                             f"{', '.join(k.name for k in known if not k.fixed)})")
    table = next((k for k in known if k.name == "table"), None)
    if table is None:
        raise ExecutionError("slide: the known objects have no 'table' to slide on")
    return tuple(known), target, table


def _drag(env: Any, known: Sequence[KnownObject], target: KnownObject, drags: Sequence[tuple[np.ndarray, float]],
          fingers_world: Sequence[float], seed: int, past: float | None = None) -> list[SlideAttempt]:
    """Plan the drags in order; execute the first the planner accepts. Every one tried is returned."""
    from zerodex.grasp.hand_model import HandModel
    from zerodex.motion import Infeasible, ManipulationSettings, build_planning_model, plan_manipulation
    from zerodex.motion.press_slide import SLIDE_DT_S, press_candidate, slide_trajectory

    candidate = press_candidate(HandModel.load(), target, fingers_world)
    model = build_planning_model(list(known), env.T_world_base(), supports=("table",))
    out: list[SlideAttempt] = []
    for direction, distance in drags:
        d = (float(direction[0]), float(direction[1]))
        plan = plan_manipulation(model, target.name, candidate, slide_trajectory(target.T_world_obj, d, distance),
                                 SLIDE_DT_S, env.robot_state().q_arm_rad, ManipulationSettings(tips_at_release=True), seed)
        if isinstance(plan, Infeasible):
            out.append(SlideAttempt(d, float(distance), f"{plan.reason} ({plan.segment})", None, past))
            continue
        report = env.execute(plan.robot_trajectory())
        back = recover_after(env, report, target.name, seed)
        out.append(SlideAttempt(d, float(distance), None, report, past, recovery=back))
        break
    if not out:
        out.append(SlideAttempt((0.0, 0.0), 0.0, "no drag to try", None, past))
    return out


def past_edge_m(obj: KnownObject, edge_y_m: float, side: float) -> float:
    """How far `obj`'s outermost point lies past the table edge at y = `edge_y_m` (m; negative:
    short of it); `side` < 0 for the edge at the table's least y, else its greatest."""
    from zerodex.grasp.edge_pinch import past_edge_m as mesh_past_edge_m

    return mesh_past_edge_m(obj.mesh_world(), edge_y_m, side)


def _past_edge(obj: KnownObject, table: KnownObject, side: float) -> tuple[float, float]:
    """(the edge's y, how far the object's outermost point lies past it (m))."""
    T = table.mesh_world().vertices
    edge = float(T[:, 1].min()) if side < 0 else float(T[:, 1].max())
    return edge, past_edge_m(obj, edge, side)


def _width_across(obj: KnownObject) -> float:
    V = obj.mesh_world().vertices
    return float(V[:, 1].max() - V[:, 1].min())
