"""Transit planning: a collision-free joint-space path between two arm configurations.

`plan_transit(model, q_start, q_goal, mode)` tries the straight joint-space line first; when it
is blocked, OMPL's RRTConnect searches the joint space with the planning model's collision query
as its validity checker (motions checked every `check_step_rad`), then shortcuts and simplifies
the path. Whatever is returned is re-checked densely (`dense_step_rad`, finer than the planner's
resolution); a path that fails the re-check is never returned.

OMPL's random numbers come from one process-wide generator, seeded on the first plan from
`seed`; later calls continue its stream (OMPL cannot be re-seeded once it has sampled).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import CollisionMode, PlanningModel


@dataclass(frozen=True)
class TransitSettings:
    """time_limit_s: planner budget; check_step_rad: planner motion resolution (rad, joint space);
    dense_step_rad: re-check resolution; simplify_time_s: simplification budget; range_rad: the
    longest edge RRTConnect grows at once (OMPL's default, a fifth of the space's extent, is
    about 5 rad with the xArm7's +-2 pi joints: long edges cost many checks). The motion checks
    every 0.03 rad (measured on the carrying transits of seeds 100-102: 14 of 14 found against
    13 of 14 at 0.01 rad, median CPU 131 vs 161 ms) leave thin contacts to the dense re-check,
    which replans at half the resolution when it finds one."""

    time_limit_s: float = 5.0
    check_step_rad: float = 0.03
    dense_step_rad: float = 0.005
    simplify_time_s: float = 0.02
    range_rad: float = 1.0
    planner: str = "batch"
    """"batch" (the default): `zerodex.motion.batch_rrt`'s RRT-Connect with batched motion checks,
    answered by the model's own `first_invalid(q (N, 7)) -> int | None` where it has one, else by
    `first_collision` under the transit's mode, one configuration at a time; its random numbers
    come from `seed` alone, so a transit is the same whatever was planned before it in the
    process. "ompl": OMPL's RRTConnect with a per-configuration validity callback, whose random
    numbers are one process-wide stream (docs/motion.md)."""
    shortcut_tries: int = 10
    """Random shortcuts after the batched planner's greedy pass (OMPL simplifies on its own)."""
    partial_extend: bool = True
    """Batched planner: a blocked extension keeps its valid part as a new node."""

    def __post_init__(self) -> None:
        if min(self.time_limit_s, self.check_step_rad, self.dense_step_rad, self.simplify_time_s, self.range_rad) <= 0:
            raise MotionError("transit settings must be positive")
        if self.planner not in ("ompl", "batch"):
            raise MotionError(f"transit planner must be 'ompl' or 'batch', got {self.planner!r}")


@dataclass(frozen=True)
class JointPath:
    """A collision-free path: (N, 7) arm configurations joined by straight joint-space segments.

    planner: "straight" or "rrtconnect"; plan_ms: planning time with simplification and the
    dense re-check; checks: collision queries spent.
    """

    q_rad: np.ndarray
    planner: str
    plan_ms: float
    checks: int

    @property
    def length_rad(self) -> float:
        """Sum of the segments' joint-space (L2) lengths."""
        return float(np.sum(np.linalg.norm(np.diff(self.q_rad, axis=0), axis=1)))


def plan_transit(
    model: PlanningModel,
    q_start_rad: np.ndarray,
    q_goal_rad: np.ndarray,
    mode: CollisionMode | None = None,
    settings: TransitSettings = TransitSettings(),
    seed: int = 0,
) -> JointPath | Infeasible:
    """A path from `q_start_rad` to `q_goal_rad` (7,) under `mode`, or Infeasible.

    Reasons: `joint_limit` or `collision:<a>/<b>` when an end itself is invalid (waypoint 0 for
    the start, 1 for the goal), `no_path` when the planner finds nothing within its time limit.
    """
    t0 = time.perf_counter()
    mode = model.default_mode() if mode is None else mode
    counter = _Counter(model, mode)
    q_start = _check_q(q_start_rad, "q_start_rad")
    q_goal = _check_q(q_goal_rad, "q_goal_rad")
    for k, q in enumerate((q_start, q_goal)):
        j = model.limits.first_violation(q)
        if j is not None:
            return Infeasible("joint_limit", k, detail=f"{'start' if k == 0 else 'goal'}: joint{j + 1} = {q[j]:.3f} rad")
        hit = model.first_collision(q, mode)
        if hit is not None:
            return Infeasible(hit.reason, k, detail=f"the {'start' if k == 0 else 'goal'} configuration collides")

    if settings.planner == "batch":
        return _plan_batched(model, counter, q_start, q_goal, settings, seed, t0)
    if _straight_line_is_free(counter, q_start, q_goal, settings):
        return JointPath(np.stack([q_start, q_goal]), "straight", (time.perf_counter() - t0) * 1000.0, counter.count)
    step = settings.check_step_rad
    bad = None
    for _ in range(PLAN_ATTEMPTS):
        budget = settings.time_limit_s - (time.perf_counter() - t0)
        if budget <= 0:
            break
        found = _rrt_connect(model, counter, q_start, q_goal, replace(settings, time_limit_s=budget, check_step_rad=step), seed)
        if found is None:
            break
        bad = first_invalid_on_path(counter, found, settings.dense_step_rad)
        if bad is None:
            return JointPath(found, "rrtconnect", (time.perf_counter() - t0) * 1000.0, counter.count)
        step /= 2  # the planner's resolution missed a thin collision: plan again, finer
    detail = f"RRTConnect found no path in {settings.time_limit_s:.1f} s"
    if bad is not None:
        detail += f" that passes the dense re-check at {settings.dense_step_rad} rad (last: {bad})"
    return Infeasible("no_path", None, detail=detail)


def _plan_batched(model, counter: "_Counter", q_start: np.ndarray, q_goal: np.ndarray,
                  settings: TransitSettings, seed: int, t0: float) -> JointPath | Infeasible:
    """The straight line, else batched RRT-Connect and shortening; the dense re-check of the
    result in one batch (a failure replans at half the motion resolution, as the OMPL path)."""
    from zerodex.motion import batch_rrt

    q0 = getattr(model, "queries", 0)

    # A model with its own batched query (the MotionBenchMaker scene) answers for its default
    # mode; otherwise the counter asks `first_collision` under this transit's mode, row by row.
    first_invalid = getattr(model, "first_invalid", None) or counter.first_invalid

    def done(path: np.ndarray, planner: str) -> JointPath:
        # Configurations the model evaluated (its `queries` counter, where it keeps one).
        return JointPath(path, planner, (time.perf_counter() - t0) * 1000.0, counter.count + getattr(model, "queries", 0) - q0)

    coarse = batch_rrt.motion_points(q_start, q_goal, settings.check_step_rad)
    if first_invalid(coarse[batch_rrt.coarse_to_fine(len(coarse))]) is None:
        dense = batch_rrt.motion_points(q_start, q_goal, settings.dense_step_rad)
        if first_invalid(dense) is None:
            return done(np.stack([q_start, q_goal]), "straight")
    rng = np.random.default_rng(seed)
    step = settings.check_step_rad
    bad = None
    for _ in range(PLAN_ATTEMPTS):
        budget = settings.time_limit_s - (time.perf_counter() - t0)
        if budget <= 0:
            break
        rrt = batch_rrt.BatchRrtSettings(time_limit_s=budget, range_rad=settings.range_rad, step_rad=step,
                                        partial_extend=settings.partial_extend)
        found = batch_rrt.rrt_connect(first_invalid, q_start, q_goal, model.limits.lower_rad, model.limits.upper_rad, rng, rrt)
        if found is None:
            break
        found = batch_rrt.shorten(first_invalid, found, step, rng, settings.shortcut_tries,
                                  deadline=time.perf_counter() + settings.simplify_time_s * 5)
        for _ in range(REPAIRS):
            k, bad = _first_dense_failure(first_invalid, counter, found, settings.dense_step_rad)
            if k is None:
                return done(found, "rrtconnect")
            # Repair the one segment at the dense resolution rather than replanning the path.
            budget = settings.time_limit_s - (time.perf_counter() - t0)
            if budget <= 0:
                break
            local = batch_rrt.BatchRrtSettings(time_limit_s=min(budget, 0.5), range_rad=settings.range_rad / 2,
                                               step_rad=settings.dense_step_rad, partial_extend=settings.partial_extend)
            piece = batch_rrt.rrt_connect(first_invalid, found[k], found[k + 1], model.limits.lower_rad,
                                          model.limits.upper_rad, rng, local)
            if piece is None:
                break
            piece = batch_rrt.shorten(first_invalid, piece, settings.dense_step_rad, rng, settings.shortcut_tries // 2,
                                      deadline=time.perf_counter() + settings.simplify_time_s * 2)
            found = np.concatenate([found[:k], piece, found[k + 2:]])
        else:
            k, bad = _first_dense_failure(first_invalid, counter, found, settings.dense_step_rad)
            if k is None:
                return done(found, "rrtconnect")
        step /= 2
    detail = f"RRT-Connect (batched) found no path in {settings.time_limit_s:.1f} s"
    if bad is not None:
        detail += f" that passes the dense re-check at {settings.dense_step_rad} rad (last: {bad})"
    return Infeasible("no_path", None, detail=detail)


REPAIRS = 3
"""Segments of a batched plan re-planned at the dense resolution before the whole is replanned."""


def _first_dense_failure(first_invalid, counter: "_Counter", path: np.ndarray, step_rad: float) -> tuple[int | None, str | None]:
    """(segment, reason) of the first configuration on the path that fails at `step_rad`, checked
    in one batch; (None, None) when the whole path passes."""
    from zerodex.motion import batch_rrt

    pts = [batch_rrt.motion_points(a, b, step_rad) for a, b in zip(path[:-1], path[1:])]
    k = first_invalid(np.concatenate(pts))
    if k is None:
        return None, None
    seg = int(np.searchsorted(np.cumsum([len(p) for p in pts]), k, side="right"))
    return seg, counter.reason(np.concatenate(pts)[k]) or "invalid"


def check_path_densely(
    model: PlanningModel, q_path_rad: np.ndarray, mode: CollisionMode | None = None, step_rad: float = 0.005
) -> Infeasible | None:
    """None when every configuration on the piecewise-linear path (N, 7) is within limits and free,
    checked at most `step_rad` apart on every joint; else the first failure (waypoint: segment).
    A vertex shared by two segments, or repeated (a hold), is checked once."""
    counter = _Counter(model, model.default_mode() if mode is None else mode)
    path = np.asarray(q_path_rad, dtype=np.float64)
    why = counter.reason(path[0])
    if why is not None:
        return Infeasible(why, 0, detail=f"dense check at {step_rad} rad")
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        span = float(np.max(np.abs(b - a)))
        if span <= 1e-12:
            continue
        n = max(1, int(math.ceil(span / step_rad)))
        for i in range(1, n + 1):
            why = counter.reason(a + (b - a) * (i / n))
            if why is not None:
                return Infeasible(why, k, detail=f"dense check at {step_rad} rad")
    return None


def first_invalid_on_path(counter: "_Counter", path: np.ndarray, step_rad: float) -> str | None:
    """Reason of the first invalid configuration on a piecewise-linear path, or None."""
    if len(path) == 1:
        return counter.reason(path[0])
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / step_rad)))
        for i in range(n + 1):
            why = counter.reason(a + (b - a) * (i / n))
            if why is not None:
                return why
    return None


def _straight_line_is_free(counter: "_Counter", q_a: np.ndarray, q_b: np.ndarray, settings: TransitSettings) -> bool:
    """The segment checked at the planner's resolution (stopping at the first hit), then at the
    dense one, visiting only the configurations the first pass did not."""
    span = float(np.max(np.abs(q_b - q_a)))
    n = max(1, int(math.ceil(span / settings.check_step_rad)))
    refine = max(1, int(math.ceil(settings.check_step_rad / settings.dense_step_rad)))
    for i in range(n + 1):
        if not counter.valid(q_a + (q_b - q_a) * (i / n)):
            return False
    for i in range(n * refine + 1):
        if i % refine and not counter.valid(q_a + (q_b - q_a) * (i / (n * refine))):
            return False
    return True


class _Counter:
    """The validity query of a mode, counting its calls."""

    def __init__(self, model: PlanningModel, mode: CollisionMode):
        self.model, self.mode, self.count = model, mode, 0

    def reason(self, q: np.ndarray) -> str | None:
        self.count += 1
        if self.model.limits.first_violation(q) is not None:
            return "joint_limit"
        hit = self.model.first_collision(q, self.mode)
        return None if hit is None else hit.reason

    def valid(self, q: np.ndarray) -> bool:
        return self.reason(q) is None

    def first_invalid(self, q_rad: np.ndarray) -> int | None:
        """The batched planner's query answered one configuration at a time, in the given order:
        the index of the first invalid row of `q_rad` (N, 7), or None."""
        for i, q in enumerate(q_rad):
            if self.reason(q) is not None:
                return i
        return None


_SEEDED = False
PLAN_ATTEMPTS = 3
"""Plans tried, each at half the previous resolution, until one passes the dense re-check."""


def _rrt_connect(
    model: PlanningModel, counter: _Counter, q_start: np.ndarray, q_goal: np.ndarray,
    settings: TransitSettings, seed: int,
) -> np.ndarray | None:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    global _SEEDED
    ou.setLogLevel(ou.LOG_WARN)
    if not _SEEDED:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL rejects seed 0
        _SEEDED = True
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    for j in range(7):
        bounds.setLow(j, float(model.limits.lower_rad[j]))
        bounds.setHigh(j, float(model.limits.upper_rad[j]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    q_buf = np.zeros(7)

    def is_valid(state) -> bool:
        for j in range(7):
            q_buf[j] = state[j]
        return counter.valid(q_buf)

    setup.setStateValidityChecker(is_valid)
    si = setup.getSpaceInformation()
    si.setStateValidityCheckingResolution(settings.check_step_rad / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for j in range(7):
        start[j], goal[j] = float(q_start[j]), float(q_goal[j])
    setup.setStartAndGoalStates(start, goal)
    planner = og.RRTConnect(si)
    planner.setRange(settings.range_rad)
    setup.setPlanner(planner)
    solved = setup.solve(settings.time_limit_s)
    if not solved or str(solved) != "Exact solution":
        return None
    setup.simplifySolution(settings.simplify_time_s)
    path = setup.getSolutionPath()
    return np.array([[path.getState(i)[j] for j in range(7)] for i in range(path.getStateCount())])


def _check_q(q: np.ndarray, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise MotionError(f"{what}: expected 7 finite joint angles (rad), got {np.asarray(q).tolist()}")
    return q.copy()
