"""Choose the grasp to execute: candidates in decreasing score, the first with a feasible plan.

`select_grasp(candidates, model, object_name, T_world_obj_traj, dt_s)` plans each candidate with
`plan_manipulation` (which rejects cheaply first: the carry's first, middle and last waypoints)
and stops at the first feasible one; every candidate tried before it comes back with its reason.
Given a time budget it also stops when the budget is spent (`GraspSelection.out_of_time`): the
candidates not tried are neither chosen nor rejected.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.manipulation import ManipulationSettings, plan_manipulation
from zerodex.motion.plan import GraspCandidate, MotionPlan
from zerodex.motion.robot_model import PlanningModel


@dataclass(frozen=True)
class GraspSelection:
    """The chosen grasp and its plan (both None when no candidate works), the rejected
    candidates with their reasons in the order tried, the time spent (ms), and whether the time
    budget ran out before every candidate was tried."""

    grasp: GraspCandidate | None
    plan: MotionPlan | None
    rejected: tuple[tuple[GraspCandidate, Infeasible], ...]
    select_ms: float
    out_of_time: bool = False

    @property
    def feasible(self) -> bool:
        return self.plan is not None

    def reason_counts(self) -> dict[str, int]:
        """How many candidates failed for each reason kind (collision pairs merged)."""
        out: dict[str, int] = {}
        for _, why in self.rejected:
            out[why.kind] = out.get(why.kind, 0) + 1
        return out


def select_grasp(
    candidates: Sequence[GraspCandidate],
    model: PlanningModel,
    object_name: str,
    T_world_obj_traj: np.ndarray,
    dt_s: float,
    q_start_rad: np.ndarray | None = None,
    settings: ManipulationSettings = ManipulationSettings(),
    seed: int = 0,
    binding_range: tuple[int, int] | None = None,
    riders: frozenset[str] = frozenset(),
    tool_contacts: frozenset[str] = frozenset(),
    time_budget_s: float | None = None,
) -> GraspSelection:
    """Try `candidates` in decreasing score (ties keep their order); return the first feasible pair.
    `binding_range`: the skill's samples; `riders`: objects carried in or on the object;
    `tool_contacts`: objects the held object may touch (see `plan_manipulation`);
    `time_budget_s`: no new candidate is started once this much time has passed (None: no budget;
    the candidate under way is finished)."""
    if time_budget_s is not None and not time_budget_s > 0:
        raise MotionError(f"select_grasp: time_budget_s must be positive or None, got {time_budget_s}")
    t0 = time.perf_counter()
    order = sorted(range(len(candidates)), key=lambda i: -candidates[i].score)
    rejected: list[tuple[GraspCandidate, Infeasible]] = []
    for n_tried, i in enumerate(order):
        if time_budget_s is not None and n_tried and time.perf_counter() - t0 >= time_budget_s:
            return GraspSelection(None, None, tuple(rejected), (time.perf_counter() - t0) * 1000.0, out_of_time=True)
        grasp = candidates[i]
        result = plan_manipulation(model, object_name, grasp, T_world_obj_traj, dt_s, q_start_rad, settings, seed,
                                   binding_range=binding_range, riders=riders,
                                   tool_contacts=tool_contacts)
        if isinstance(result, MotionPlan):
            return GraspSelection(grasp, result, tuple(rejected), (time.perf_counter() - t0) * 1000.0)
        rejected.append((grasp, result))
    return GraspSelection(None, None, tuple(rejected), (time.perf_counter() - t0) * 1000.0)
