"""`zerodex bench motion`, our suite: motion problems drawn from the simulated scenarios.

Per scenario and seed (the scene's known objects only):
    tracking            the carry of the first feasible stand-in grasp, tracked by the IK
    home_to_pregrasp    transit from home to that grasp's pregrasp configuration, hand open
    lifted_to_place     transit carrying the object, from the carry's first configuration with the
                        object 5 cm above its rest to the release configuration (over the other
                        objects)
    select_grasp_50     select_grasp over 50 stand-in candidates on the transfer resampled to 100
                        waypoints (the time to the first feasible plan, rejections included)
    infeasible_far      a palm line ending 1.2 m beyond the arm's reach: must be Infeasible
    infeasible_table    a palm pose 5 cm inside the table top: must be Infeasible
    tool_<skill>        select_grasp over the 16 stand-in candidates on a parametric pour, sweep,
                        hammer or wok toss above the object's rest (binding skill between a free
                        carry and a free put-down); infeasible by construction where the held
                        object's own path comes closer to another obstacle than the carried
                        clearance (`held_path_obstacles`: no grasp can keep it away), else
                        expected feasible (not proven: success is the share planned); the held
                        segments are re-checked independently
A feasible answer is judged by an independent re-check at ten times the planner's resolution
(0.001 rad) on a model of the same scene without the clearance margin: a real contact there, or
any feasible answer to an infeasible problem, counts as `false_feasible`; a path that only comes
closer than the 1 cm margin somewhere between the planner's checks counts as a
`clearance_violation`. A failure counts at the 5 s limit in the time statistics.
MotionBenchMaker's problem sets (the external yardstick) are in `zerodex.bench.motionbenchmaker`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from zerodex.bench.motion_problems import (
    TOOL_SKILLS,
    held_path_obstacles,
    scenario_problem,
    tool_trajectory,
    top_down_candidates,
)
from zerodex.motion import (
    CollisionMode,
    Infeasible,
    MotionPlan,
    TransitSettings,
    build_planning_model,
    check_path_densely,
    select_grasp,
    solve_palm_pose,
    track_palm_poses,
)
from zerodex.motion.transit import JointPath, plan_transit

PICK_SCENARIOS = ("throw_away_trash", "cluttered_precise_pick_place", "organize_objects", "place_pot_on_stove", "cooking")
TIME_LIMIT_S = 5.0
INDEPENDENT_STEP_RAD = 0.001
CLEARANCE_SAMPLES = 20
#: Waypoints of the trajectory select_grasp is timed on (50 candidates: 25 yaws x 2 pitches).
SELECT_WAYPOINTS = 100
#: The carrying transit starts once the object is this far above where it rested (m).
LIFT_FOR_TRANSIT_M = 0.05
#: Each transit is planned by both planners from the same start and goal, side by side.
PLANNER_NAMES = {"ompl": "rrtconnect", "batch": "batch_rrt"}
#: select_grasp's rows: the tracking IK, and transits by the default planner (`TransitSettings`).
SELECTION_LABEL = f"mink+{PLANNER_NAMES[TransitSettings().planner]}"


@dataclass
class Outcome:
    """One problem's result: feasible answer or not, the label by construction, times and path."""

    family: str
    planner: str
    expect_feasible: bool
    feasible: bool
    plan_ms: float
    cpu_ms: float | None = None
    false_feasible: bool = False
    clearance_violation: bool = False
    problem: str = ""
    path_length_rad: float | None = None
    min_clearance_mm: float | None = None
    tracking_ms_per_waypoint: float | None = None
    tracking_cpu_ms_per_waypoint: float | None = None
    note: str = ""


@dataclass
class MotionBenchReport:
    outcomes: list[Outcome] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)


def run_motion_bench(
    scenarios: tuple[str, ...] = PICK_SCENARIOS,
    seeds: tuple[int, ...] = tuple(range(20)),
    progress: Callable[[int, int], None] | None = None,
) -> MotionBenchReport:
    report = MotionBenchReport()
    total = len(scenarios) * len(seeds)
    done = 0
    for name in scenarios:
        for seed in seeds:
            try:
                _run_scene(name, seed, report)
            finally:
                done += 1
                if progress is not None:
                    progress(done, total)
    return report


def _run_scene(name: str, seed: int, report: MotionBenchReport) -> None:
    first = len(report.outcomes)
    try:
        _plan_scene(name, seed, report)
    finally:
        for o in report.outcomes[first:]:
            o.problem = f"{name} seed {seed}"


def _plan_scene(name: str, seed: int, report: MotionBenchReport) -> None:
    problem = scenario_problem(name, seed)
    model = build_planning_model(problem.known, problem.T_world_base)
    # The judge of false feasibility: the same scene without the clearance margin, so that only
    # a real contact (or the carried object deeper than its tolerance) counts.
    judge = build_planning_model(problem.known, problem.T_world_base, clearance_m=0.0, support_clearance_m=0.0,
                                 carried_clearance_m=0.0)
    home = model.home_q_arm_rad
    settings = TransitSettings(time_limit_s=TIME_LIMIT_S)
    planners = (replace(settings, planner="ompl"), settings)
    sel = select_grasp(problem.candidates, model, problem.object_name, problem.T_world_obj_traj, problem.dt_s)
    if not sel.feasible:
        report.skipped.append(f"{name} seed {seed}: no feasible stand-in grasp ({sel.reason_counts()})")
    else:
        plan: MotionPlan = sel.plan
        grasp = sel.grasp
        carry_mode = _carry_mode(model, problem.object_name, grasp, problem.T_world_obj_traj)
        T_palm = problem.T_world_obj_traj @ grasp.T_obj_palm
        t0, c0 = time.perf_counter(), time.process_time()
        tracked = track_palm_poses(model, T_palm, problem.dt_s, home, carry_mode)
        ms, cpu = (time.perf_counter() - t0) * 1000.0, (time.process_time() - c0) * 1000.0
        ok = not isinstance(tracked, Infeasible)
        report.outcomes.append(Outcome(
            "tracking", "mink", True, ok, ms if ok else TIME_LIMIT_S * 1000.0, cpu_ms=cpu,
            tracking_ms_per_waypoint=ms / len(T_palm), tracking_cpu_ms_per_waypoint=cpu / len(T_palm),
            false_feasible=ok and _fails_independent_check(judge, tracked.q_rad, carry_mode),
            clearance_violation=ok and _fails_independent_check(model, tracked.q_rad, carry_mode),
        ))
        q_pregrasp = plan.segment("approach").q_rad[0]
        q_release = plan.segment("release").q_rad[0]
        # As the pipeline plans it: the home hand may already be inside the margin of an object
        # beside it (`CollisionMode.hand_near`), and may come as close as touching it.
        start_mode = replace(model.default_mode(), hand_near=model.hand_within_margin(home, model.default_mode()))
        for s in planners:
            report.outcomes.append(_transit_outcome(model, judge, "home_to_pregrasp", home, q_pregrasp, start_mode, s, seed))
        if ok:
            z = problem.T_world_obj_traj[:, 2, 3]
            k_lift = int(np.argmax(z >= z[0] + LIFT_FOR_TRANSIT_M)) if np.any(z >= z[0] + LIFT_FOR_TRANSIT_M) else 0
            for s in planners:
                report.outcomes.append(
                    _transit_outcome(model, judge, "lifted_to_place", tracked.q_rad[k_lift], q_release, carry_mode, s, seed)
                )

    # select_grasp over 50 candidates on a 100-waypoint trajectory (the goal: under 2 s).
    obj_known = {o.name: o for o in problem.known}[problem.object_name]
    table_top_z = {o.name: o for o in problem.known}["table"].mesh_world().vertices[:, 2].max()
    many = top_down_candidates(obj_known, n_yaw=25, table_top_z_m=float(table_top_z))
    traj100 = _resample(problem.T_world_obj_traj, SELECT_WAYPOINTS)
    duration = (len(problem.T_world_obj_traj) - 1) * problem.dt_s
    t0, c0 = time.perf_counter(), time.process_time()
    sel50 = select_grasp(many, model, problem.object_name, traj100, duration / (SELECT_WAYPOINTS - 1))
    report.outcomes.append(Outcome(
        "select_grasp_50", SELECTION_LABEL, True, sel50.feasible, (time.perf_counter() - t0) * 1000.0,
        cpu_ms=(time.process_time() - c0) * 1000.0, note=f"{len(sel50.rejected)} rejected",
    ))

    # Tool trajectories (parametric skills, binding in the middle), over the scene's 16 candidates.
    for skill in TOOL_SKILLS:
        tool = tool_trajectory(obj_known, skill, float(table_top_z))
        # Infeasible by construction where the held object's own path meets another obstacle.
        blocked = held_path_obstacles(model, problem.object_name, tool.T_world_obj_traj)
        t0, c0 = time.perf_counter(), time.process_time()
        sel_t = select_grasp(problem.candidates, model, problem.object_name, tool.T_world_obj_traj, tool.dt_s,
                             binding_range=tool.binding_range)
        ms, cpu = (time.perf_counter() - t0) * 1000.0, (time.process_time() - c0) * 1000.0
        bad = sel_t.feasible and (bool(blocked) or _plan_fails_independent_check(judge, sel_t.plan, problem.object_name))
        reasons = sel_t.reason_counts()
        note = f"{len(sel_t.rejected)} rejected {reasons}" + (f"; {sel_t.grasp.label}" if sel_t.feasible else "")
        if blocked:
            note += "; infeasible by construction, the held object meets " + ", ".join(
                f"{n} ({k} poses)" for n, k in sorted(blocked.items()))
        report.outcomes.append(Outcome(
            f"tool_{skill}", SELECTION_LABEL, not blocked, sel_t.feasible,
            ms if sel_t.feasible or blocked else TIME_LIMIT_S * 1000.0, cpu_ms=cpu, false_feasible=bad, note=note,
        ))

    # Infeasible by construction.
    q0 = home
    T_home = model.T_world_palm(q0)
    far = np.repeat(T_home[None], 20, axis=0)
    reach_dir = T_home[:3, 3] - model.T_world_base[:3, 3]
    reach_dir[2] = 0.0
    reach_dir /= np.linalg.norm(reach_dir)
    far[:, :3, 3] += np.linspace(0.0, 1.2, 20)[:, None] * reach_dir[None]
    t0, c0 = time.perf_counter(), time.process_time()
    r = track_palm_poses(model, far, problem.dt_s, q0)
    report.outcomes.append(Outcome("infeasible_far", "mink", False, not isinstance(r, Infeasible),
                                   (time.perf_counter() - t0) * 1000.0, cpu_ms=(time.process_time() - c0) * 1000.0,
                                   false_feasible=not isinstance(r, Infeasible)))
    obj = {o.name: o for o in problem.known}[problem.object_name]
    T_in = T_home.copy()
    T_in[:2, 3] = obj.T_world_obj[:2, 3]
    table_top = {o.name: o for o in problem.known}["table"].mesh_world().vertices[:, 2].max()
    T_in[2, 3] = table_top - 0.05
    t0, c0 = time.perf_counter(), time.process_time()
    r = solve_palm_pose(model, T_in, q0)
    report.outcomes.append(Outcome("infeasible_table", "mink", False, not isinstance(r, Infeasible),
                                   (time.perf_counter() - t0) * 1000.0, cpu_ms=(time.process_time() - c0) * 1000.0,
                                   false_feasible=not isinstance(r, Infeasible)))


def _transit_outcome(model, judge, family, qa, qb, mode, settings, seed) -> Outcome:
    label = f"straight+{PLANNER_NAMES[settings.planner]}"
    c0 = time.process_time()
    result = plan_transit(model, qa, qb, mode, settings, seed)
    cpu = (time.process_time() - c0) * 1000.0
    if isinstance(result, Infeasible):
        return Outcome(family, label, True, False, settings.time_limit_s * 1000.0, cpu_ms=cpu, note=result.reason)
    path: JointPath = result
    if path.plan_ms > settings.time_limit_s * 1000.0:  # found, but after the limit: a failure
        return Outcome(family, label, True, False, settings.time_limit_s * 1000.0, cpu_ms=cpu,
                       note=f"{path.planner} path after {path.plan_ms:.0f} ms")
    # The robot's clearance only: a carried object starts resting on the table by design.
    robot_only = CollisionMode(mode.hand_rad, ignored=mode.ignored | ({mode.attached} if mode.attached else set()))
    clearance = min(model.min_clearance_m(q, robot_only) for q in _samples_along(path.q_rad, CLEARANCE_SAMPLES))
    judged = check_path_densely(judge, path.q_rad, mode, INDEPENDENT_STEP_RAD)
    return Outcome(
        family, label, True, True, min(path.plan_ms, settings.time_limit_s * 1000.0), cpu_ms=cpu,
        false_feasible=judged is not None,
        clearance_violation=_fails_independent_check(model, path.q_rad, mode),
        path_length_rad=path.length_rad, min_clearance_mm=clearance * 1000.0,
        note=path.planner + ("" if judged is None else f"; judge: {judged.reason} on segment {judged.waypoint}"),
    )


def _resample(T_traj: np.ndarray, n: int) -> np.ndarray:
    """(n, 4, 4) poses along a trajectory by linear interpolation of the positions (the stand-in
    transfer keeps its orientation)."""
    s_old = np.linspace(0.0, 1.0, len(T_traj))
    s_new = np.linspace(0.0, 1.0, n)
    out = np.repeat(T_traj[:1], n, axis=0)
    for j in range(3):
        out[:, j, 3] = np.interp(s_new, s_old, T_traj[:, j, 3])
    return out


def _plan_fails_independent_check(judge, plan: MotionPlan, object_name: str) -> bool:
    """The held segments (carry, skill, put_down) of a plan re-checked at INDEPENDENT_STEP_RAD
    on the judge model, the object in the palm."""
    mode = _carry_mode(judge, object_name, plan.grasp, None)
    return any(_fails_independent_check(judge, seg.q_rad, mode) for seg in plan.segments
               if seg.kind in ("carry", "skill", "put_down"))


def _carry_mode(model, object_name: str, grasp, T_world_obj_traj: np.ndarray | None) -> CollisionMode:
    """The carrying mode `plan_manipulation` uses: the object in the palm, allowed its 3 mm only into
    what it rests on at the trajectory's ends (every obstacle when no trajectory is given: the judge
    of a whole plan, whose ends it does not know)."""
    rests = None if T_world_obj_traj is None else model.resting_on(object_name, T_world_obj_traj)
    return CollisionMode(grasp.hand_closed_rad, attached=object_name, T_palm_obj=np.linalg.inv(grasp.T_obj_palm),
                         carried_rests_on=rests)


def _fails_independent_check(model, q_path: np.ndarray, mode) -> bool:
    return check_path_densely(model, q_path, mode, INDEPENDENT_STEP_RAD) is not None


def _samples_along(path: np.ndarray, n: int) -> list[np.ndarray]:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0:
        return [path[0]]
    out = []
    for u in np.linspace(0.0, s[-1], n):
        k = min(int(np.searchsorted(s, u, side="right")) - 1, len(seg) - 1)
        a = (u - s[k]) / seg[k] if seg[k] > 0 else 0.0
        out.append(path[k] + a * (path[k + 1] - path[k]))
    return out


def report_rows(report: MotionBenchReport) -> list[dict[str, object]]:
    """The issue's JSON rows: one per family and planner, plus a 'family: all' row per planner."""
    rows = []
    families = sorted({(o.family, o.planner) for o in report.outcomes})
    for planner in sorted({p for _, p in families}):
        groups = [(f, [o for o in report.outcomes if o.family == f and o.planner == planner]) for f, p in families if p == planner]
        groups.append(("all", [o for o in report.outcomes if o.planner == planner]))
        for family, items in groups:
            rows.append(_row(family, planner, items))
    return rows


def _row(family: str, planner: str, items: list[Outcome]) -> dict[str, object]:
    feasible_labelled = [o for o in items if o.expect_feasible]
    ms = np.array([o.plan_ms for o in items]) if items else np.array([])
    lengths = [o.path_length_rad for o in items if o.path_length_rad is not None]
    clear = [o.min_clearance_mm for o in items if o.min_clearance_mm is not None]
    track = [o.tracking_ms_per_waypoint for o in items if o.tracking_ms_per_waypoint is not None]
    track_cpu = [o.tracking_cpu_ms_per_waypoint for o in items if o.tracking_cpu_ms_per_waypoint is not None]
    cpu = [o.cpu_ms for o in items if o.cpu_ms is not None]
    correct = [o for o in items if o.feasible == o.expect_feasible and not o.false_feasible]
    return {
        "suite": "ours",
        "family": family,
        "planner": planner,
        "problems": len(items),
        "success_frac": (len(correct) / len(items)) if items else None,
        "feasible_success_frac": (sum(o.feasible and not o.false_feasible for o in feasible_labelled) / len(feasible_labelled))
        if feasible_labelled else None,
        "false_feasible": sum(o.false_feasible for o in items),
        "clearance_violations": sum(o.clearance_violation for o in items),
        "plan_ms_median": float(np.median(ms)) if len(ms) else None,
        "plan_ms_p95": float(np.percentile(ms, 95)) if len(ms) else None,
        "path_length_rad_median": float(np.median(lengths)) if lengths else None,
        "min_clearance_mm_median": float(np.median(clear)) if clear else None,
        "tracking_ms_per_waypoint": float(np.median(track)) if track else None,
        "plan_cpu_ms_median": float(np.median(cpu)) if cpu else None,
        "tracking_cpu_ms_per_waypoint": float(np.median(track_cpu)) if track_cpu else None,
    }


def report_to_json(report: MotionBenchReport, machine: dict[str, object]) -> dict[str, object]:
    """The issue's JSON, with the load average the run saw (wall times on a shared machine stretch
    with it; the *_cpu_* figures count this process's CPU time only)."""
    failures = [
        {"problem": o.problem, "family": o.family, "feasible": o.feasible, "expected_feasible": o.expect_feasible,
         "false_feasible": o.false_feasible, "clearance_violation": o.clearance_violation, "note": o.note}
        for o in report.outcomes
        if o.feasible != o.expect_feasible or o.false_feasible or o.clearance_violation
    ]
    return {"machine": {**machine, "load_average": list(_load_average())}, "results": report_rows(report),
            "failures": failures, "skipped": list(report.skipped)}


def _load_average() -> tuple[float, ...]:
    try:
        import os

        return tuple(round(x, 2) for x in os.getloadavg())
    except OSError:
        return ()


def report_table(report: MotionBenchReport):
    from rich.table import Table

    table = Table(title="motion bench, suite 'ours' (success on infeasible problems: answered Infeasible; "
                        "feas. succ.: on the problems expected feasible)")
    cols = ("family", "planner", "problems", "success", "feas. succ.", "false feas.", "clear. viol.", "ms median", "ms p95", "cpu ms",
            "path rad", "clear. mm", "track ms/wp", "track cpu")
    for c in cols:
        table.add_column(c, no_wrap=c in ("family", "planner"))  # the other columns give way on a narrow terminal

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    for r in report_rows(report):
        table.add_row(
            r["family"], r["planner"], str(r["problems"]), f(r["success_frac"], ".3f"), f(r["feasible_success_frac"], ".3f"),
            str(r["false_feasible"]),
            str(r["clearance_violations"]),
            f(r["plan_ms_median"], ".1f"), f(r["plan_ms_p95"], ".1f"), f(r["plan_cpu_ms_median"], ".1f"),
            f(r["path_length_rad_median"], ".2f"), f(r["min_clearance_mm_median"], ".1f"),
            f(r["tracking_ms_per_waypoint"], ".2f"), f(r["tracking_cpu_ms_per_waypoint"], ".2f"),
        )
    return table
