"""The single-step pipeline: capture, ground, object trajectory, grasps, motion, execute, observe.

`run_single_step` takes any `Env` (the simulator's or a real rig's) and a VLM backend, runs the
stages in order, saves each stage's value to the run directory as it completes (so that
`resume=True` continues from the last completed one), and returns an `EpisodeReport`. A stage
that cannot produce its value ends the episode with a `StageFailure`; the closed loop acts on it.
Success against the task's conditions is judged by the caller (only a simulator can).
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from zerodex.capture import Capture, save_capture
from zerodex.env import Env, ExecutionReport
from zerodex.errors import ZeroDexError
from zerodex.execution.errors import ExecutionError
from zerodex.execution.stage_store import StageStore
from zerodex.execution.stages import STAGES, StageFailure
from zerodex.grasp.errors import GraspError
from zerodex.grasp.generate import GenerationResult
from zerodex.known_objects import KnownObject, save_known_objects

#: Called as progress(stage, status) with status "start", "done", "resumed" or "failed".
Progress = Callable[[str, str], None]


#: The default `PipelineSettings.power_hold_scale`: a power grasp's squeeze margin (0.15 rad) times
#: this is 0.2 rad, at which a finger's servo (5 N m/rad) stalled on the object gives its 1 N m limit.
POWER_HOLD_SCALE = 4.0 / 3.0
#: Grounding methods: ours (multi-view) and the single-view RGB-D baselines (stereo or exact depth).
GROUNDING_METHODS = ("ours", "rgbd_stereo", "rgbd_exact")


@dataclass(frozen=True)
class PipelineSettings:
    """What the stages are asked to do.

    grounder_config   a `grounding.GrounderConfig` (None: its defaults; the mesh-aware method)
    grounding_method  "ours" (the Grounder on every view), "rgbd_stereo" (the single-view RGB-D
                      baseline: the Grounder on the stereo pair's left camera alone, its points
                      lifted with StereoSGBM depth from the pair, free points, not mesh-aware) or
                      "rgbd_exact" (the same baseline with the capture's own depth image of that
                      camera: in simulation the renderer's, an ideal depth sensor)
    grasp_method      template, optimize, auto, or edge_pinch (`grasp.edge_pinch`: a flat object
                      overhanging the table's edge, pinched across its thickness; what the retry
                      after a slide uses)
    region_points     the grasp region from the affordance vote: "vertices" (the joined mesh
                      vertices, each with the normal of the nearest surface point; the default)
                      or "dense" (its surface samples with their normals). Measured again on
                      the task benchmark's tuning seeds 100-119 (2026-12-18, docs/tasks.md):
                      the pick scenarios 27 of 60 with the vertices, 24 with dense samples;
                      pour_kettle 2 and 4 of 20
    num_validate      most grasps validated in physics per episode, in rank order, before motion
                      is planned for them (a failed validation costs 10-130 ms, a motion plan
                      0.3-1 s; 0: no validation, the first arm-feasible grasp runs)
    num_validate_per_region  most of them spent on one region before the wider regions get
                      their turn (a pot whose grounded handle gave no passing grasp had one on
                      its other handle, tuning seed 102)
    num_carry_validate  when no grasp passed both the six-axis validation and motion, most grasps
                      that failed the six-axis validation under a load (not the touch,
                      penetration or squeeze checks) then checked against the loads of the
                      object's own trajectory (`grasp.carry.validate_carry`), each planned by
                      motion when it holds (0: no such fallback)
    max_candidates    grasps handed to motion selection, best first
    motion_budget_s   wall time (s) the motion stage may spend on selection, validation and wider
                      regions before it gives up (None: no limit): a scene in which every grasp
                      fails late in a long skill otherwise takes minutes (hammer tuning seeds:
                      48-85 candidates, 60-120 s); the candidate under way is finished
    level_resting     level each resting object's estimate on the face it rests on before it is
                      settled on its support (`support.settle_on_supports(level=True)`): the
                      flat-based objects' vertex heights come out exact, but the task
                      benchmark's tuning seeds 100-109 went from 24 to 20 of 70 (2026-12-18,
                      docs/tasks.md), so it is off
    edge_pinch        a `grasp.edge_pinch.EdgePinchSettings` for the edge pinch (None: its defaults)
    slide_flat_objects  when no grasp of a flat object lying on the table (at most
                      `FLAT_THICKNESS_M` thick) can be taken, drag it under the fingertips until it
                      overhangs the table's edge (`execution.slide.slide_to_edge`, the drags ending
                      nearest the arm's base first) and run the subtask again from a new capture with
                      the edge pinch (the first attempt's grounding kept: the object's estimate is
                      new, what the VLM chose is not), in the run directory's `edge_pinch/`
    recover_after_failure  when the execution stops part-way (a lost grasp, a collision, a tracking
                      error or a timeout; never after a stop or a driver fault), open the hand, lift
                      it and go home (`execution.recovery.recover`; the stage's summary keeps its
                      outcome), so that the next attempt plans from home, not from where it stopped
    power_hold_scale  how firmly a power grasp (a template wrap, an optimizer grasp) is held
                      from the close to the release: its squeeze margin (0.15 rad a finger,
                      0.1 rad the thumb bend, past where the contact stopped it) times this in
                      the closed-hand command (`motion.hold_command`). At 4/3 a finger stalled on
                      the object presses with its drive's torque limit (0.2 rad x 5 N m/rad =
                      1 N m, about 10 N at the tip; the thumb 1.07 of its 1.5 N m) instead of
                      0.75 N m, as the real hand's force-limited close does; the grasp is still
                      validated at its squeeze (the weaker grip). Pinches keep their squeeze
                      (`grasp_input.POWER_GRASP_METHODS`). 1: hold at the squeeze
    seed              seeds the grasp sampler and the transit planner
    """

    grounder_config: Any = None
    grasp_method: str = "auto"
    grounding_method: str = "ours"
    region_points: str = "vertices"
    num_validate: int = 96
    num_validate_per_region: int = 48
    num_carry_validate: int = 24
    max_candidates: int = 48
    motion_budget_s: float | None = 45.0
    level_resting: bool = False
    edge_pinch: Any = None
    slide_flat_objects: bool = True
    recover_after_failure: bool = True
    power_hold_scale: float = POWER_HOLD_SCALE
    seed: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.power_hold_scale) and 1.0 <= self.power_hold_scale <= 2.0):
            raise ExecutionError(f"pipeline: power_hold_scale must lie in [1, 2], got {self.power_hold_scale}")
        if self.grasp_method not in ("template", "optimize", "auto", "edge_pinch"):
            raise ExecutionError("pipeline: grasp_method must be template, optimize, auto or edge_pinch, got "
                                 f"{self.grasp_method!r}")
        if self.grounding_method not in GROUNDING_METHODS:
            raise ExecutionError(f"pipeline: grounding_method must be one of {', '.join(GROUNDING_METHODS)}, "
                                 f"got {self.grounding_method!r}")
        if self.region_points not in ("dense", "vertices"):
            raise ExecutionError(f"pipeline: region_points must be dense or vertices, got {self.region_points!r}")
        if self.num_validate < 0 or self.max_candidates < 1 or self.num_validate_per_region < 1 or \
                self.num_carry_validate < 0:
            raise ExecutionError("pipeline: num_validate and num_carry_validate must be >= 0, num_validate_per_region "
                                 "and max_candidates >= 1")
        if self.motion_budget_s is not None and not self.motion_budget_s > 0:
            raise ExecutionError(f"pipeline: motion_budget_s must be positive or None, got {self.motion_budget_s}")


@dataclass(frozen=True, eq=False)
class EpisodeReport:
    """One episode of the single-step pipeline.

    values      stage -> the stage's value ((Capture, known objects), GroundingResult,
                ObjectTrajectory, GenerationResult, GraspChoice, ExecutionReport,
                (Capture, known objects))
    failure     why it stopped, or None when every stage completed
    failed_value  what the failing stage produced before it failed (the rejected grasps, the
                execution report of a dropped object), or None
    resumed     the stages taken from an earlier run of the same directory
    wall_s      stage -> wall-clock seconds spent in this run (resumed stages: 0)
    preparation  None, or when a flat object was slid to the table's edge and the subtask run again
                (`PipelineSettings.slide_flat_objects`): the first attempt's failure, the slide
                (`SlideResult.to_json()`), its wall time and the retry's folder; the report's
                stages are then the retry's
    """

    instruction: str | None
    values: dict[str, Any]
    failure: StageFailure | None
    resumed: tuple[str, ...]
    wall_s: dict[str, float] = field(default_factory=dict)
    failed_value: Any = None
    preparation: dict[str, Any] | None = None

    @property
    def completed(self) -> bool:
        return self.failure is None and all(s in self.values for s in STAGES)

    @property
    def execution(self) -> ExecutionReport | None:
        return self.values.get("execution")

    def to_json(self) -> dict[str, Any]:
        return {
            "format": "zerodex-episode",
            "version": 1,
            "instruction": self.instruction,
            "completed": self.completed,
            "stages_done": [s for s in STAGES if s in self.values],
            "resumed": list(self.resumed),
            "failure": None if self.failure is None else self.failure.to_json(),
            "wall_s": dict(self.wall_s),
            "preparation": self.preparation,
        }


def run_single_step(
    env: Env,
    backend: Any,
    run_dir: str | Path,
    instruction: str | None = None,
    settings: PipelineSettings = PipelineSettings(),
    resume: bool = False,
    progress: Progress | None = None,
    action_store: Any = None,
    given: dict[str, Any] | None = None,
) -> EpisodeReport:
    """Run one subtask on `env` with the VLM `backend`, writing every stage under `run_dir`.

    resume: take the stages already recorded in `run_dir` and continue after the last one (the
    environment must be in the state that stage left it in: a fresh simulated scene for anything
    before execution). given: stage -> value taken as that stage's result instead of running it
    (recorded as such; the retry after a slide keeps the first attempt's grounding)."""
    root = Path(run_dir)
    retry_dir = root / EDGE_PINCH_DIR
    if resume and (retry_dir / SLIDE_FILE).exists():
        return _resume_after_slide(env, backend, root, instruction, settings, progress, action_store)
    store = StageStore(root)
    done = store.completed() if resume else ()
    if not resume:
        store.clear_from(STAGES[0])
        _remove_tree(retry_dir)
    values: dict[str, Any] = {s: store.load(s) for s in done}
    for stage, value in (given or {}).items():
        if stage not in values:
            values[stage] = value
            store.save(stage, value, {"given": True})
    wall: dict[str, float] = {s: 0.0 for s in done}
    say = progress or (lambda stage, status: None)
    for s in done:
        say(s, "resumed")
    if "execution" in done and "observation" not in done:
        raise ExecutionError(f"{root}: the execution stage is recorded but the observation is not; the robot has "
                             "moved since, so the run cannot be resumed from there (start a new run)")

    runners: dict[str, Callable[[], Any]] = {
        "capture": lambda: _capture(env, root, level=settings.level_resting),
        "grounding": lambda: _ground(backend, values["capture"], instruction, settings, root),
        "trajectory": lambda: _trajectory(values["grounding"], values["capture"], action_store, env),
        "grasps": lambda: _grasps(env, values["grounding"], values["capture"], values.get("trajectory"), settings),
        "motion": lambda: _motion(env, values, settings),
        "execution": lambda: _execute(env, values["motion"], root, settings),
        "observation": lambda: _capture(env, root, folder="capture_after", level=settings.level_resting),
    }
    failure: StageFailure | None = None
    failed_value: Any = None
    for stage in STAGES:
        if stage in values:
            continue
        say(stage, "start")
        t0 = time.perf_counter()
        try:
            outcome = runners[stage]()
        except ZeroDexError as exc:  # an input a stage cannot use fails that stage, typed, like its own failures
            outcome = StageFailure(stage, "error", f"{type(exc).__name__}: {exc}")
        wall[stage] = time.perf_counter() - t0
        if isinstance(outcome, StageFailure):
            outcome = _Outcome(None, {}, outcome)
        elif isinstance(outcome, tuple):
            outcome = _Outcome(*outcome)
        if outcome.failure is not None:
            failure, failed_value = outcome.failure, outcome.value
            store.save_failure(stage, {**outcome.summary, "failure": failure.to_json(), "wall_s": wall[stage]})
            say(stage, "failed")
            break
        values[stage] = outcome.value
        store.save(stage, outcome.value, {**outcome.summary, "wall_s": wall[stage]})
        say(stage, "done")
    report = EpisodeReport(instruction, values, failure, tuple(done), wall, failed_value)
    flat = _flat_object_without_grasp(report, settings)
    if flat is not None:
        return _slide_and_pinch(env, root, flat, report, settings, progress, action_store)
    return report


# ------------------------------------------------------------------- a flat object: slide, then pinch
#: An object at most this thick (m, its estimate's vertical extent) lying on the table is flat: no
#: grasp of the generators holds it there, the edge pinch does once it overhangs the edge.
FLAT_THICKNESS_M = 0.015
#: The retry's folder in the run directory, and the slide's record in it.
EDGE_PINCH_DIR = "edge_pinch"
SLIDE_FILE = "slide.json"


def _flat_object_without_grasp(report: EpisodeReport, settings: PipelineSettings) -> KnownObject | None:
    """The manipulated object when the episode ended without a grasp the arm can take
    (`no_grasp` at the grasp or motion stage), it is flat and lies on the table, and sliding is on."""
    from zerodex.execution.support import support_under

    failure = report.failure
    if (not settings.slide_flat_objects or settings.grasp_method == "edge_pinch" or failure is None
            or failure.code != "no_grasp" or failure.stage not in ("grasps", "motion")
            or "grounding" not in report.values or "trajectory" not in report.values):
        return None
    captured, name = report.values["capture"], getattr(report.values["grounding"], "manipulated_object", None)
    if not (isinstance(captured, tuple) and len(captured) == 2) or name is None:
        return None
    known = captured[1]
    obj = next((o for o in known if isinstance(o, KnownObject) and o.name == name), None)
    if obj is None or obj.fixed:
        return None
    z = obj.mesh_world().vertices[:, 2]
    under = support_under(obj.name, list(known))
    if float(z.max() - z.min()) > FLAT_THICKNESS_M or under is None or under.name != "table":
        return None
    return obj


def _slide_and_pinch(env: Env, root: Path, obj: KnownObject, first: EpisodeReport, settings: PipelineSettings,
                     progress: Progress | None, action_store: Any) -> EpisodeReport:
    """Drag `obj` to the table's edge; when it overhangs it, run the subtask again in `edge_pinch/`
    from a new capture with the first attempt's grounding and the edge pinch."""
    from zerodex.atomic import write_json_atomic
    from zerodex.execution.slide import slide_to_edge

    say = progress or (lambda stage, status: None)
    retry_dir = root / EDGE_PINCH_DIR
    say("slide to the edge", "start")
    t0 = time.perf_counter()
    try:
        slide = slide_to_edge(env, obj.name, near_arm=True, seed=settings.seed)
        slide_doc: dict[str, Any] = slide.to_json()
    except ZeroDexError as exc:  # a slide the planner or the estimate refuses leaves the first failure
        slide, slide_doc = None, {"object": obj.name, "done": False, "error": f"{type(exc).__name__}: {exc}"}
    wall = time.perf_counter() - t0
    write_json_atomic(retry_dir / SLIDE_FILE, {**slide_doc, "wall_s": wall})
    prep = {"first_failure": first.failure.to_json(), "slide": slide_doc,
            "slide_wall_s": wall, "run_dir": EDGE_PINCH_DIR, "first_wall_s": dict(first.wall_s)}
    if slide is None or not slide.done:
        say("slide to the edge", "failed")
        why = slide_doc.get("error") or f"it ends {100 * (slide.past_edge_m or 0.0):.1f} cm past the edge"
        failure = StageFailure(first.failure.stage, first.failure.code,
                               f"{first.failure.detail}; slid towards the table's edge for an edge pinch: not there ({why})")
        return replace(first, failure=failure, preparation=prep)
    say("slide to the edge", "done")
    retry = run_single_step(env, None, retry_dir, first.instruction, replace(settings, grasp_method="edge_pinch"),
                            progress=progress, action_store=action_store,
                            given={"grounding": first.values["grounding"]})
    walls = {s: first.wall_s.get(s, 0.0) + retry.wall_s.get(s, 0.0) for s in STAGES if s in first.wall_s or s in retry.wall_s}
    return replace(retry, resumed=first.resumed, preparation=prep, wall_s={**walls, "slide": wall})


def _resume_after_slide(env: Env, backend: Any, root: Path, instruction: str | None, settings: PipelineSettings,
                        progress: Progress | None, action_store: Any) -> EpisodeReport:
    """`resume` of a run whose flat object was slid: only a finished retry can be taken up (the
    slide moved the robot and the object; the environment no longer matches the first attempt)."""
    import json

    retry_dir = root / EDGE_PINCH_DIR
    retry_store = StageStore(retry_dir)
    if "observation" not in retry_store.completed():
        raise ExecutionError(f"{root}: the object was slid to the table's edge ({retry_dir / SLIDE_FILE}) and the retry "
                             "did not finish; the robot has moved since, so the run cannot be resumed (start a new run)")
    retry = run_single_step(env, backend, retry_dir, instruction, replace(settings, grasp_method="edge_pinch"),
                            resume=True, progress=progress, action_store=action_store)
    slide_doc = json.loads((retry_dir / SLIDE_FILE).read_text())
    return replace(retry, preparation={"first_failure": None, "slide": slide_doc, "slide_wall_s": slide_doc.get("wall_s"),
                                       "run_dir": EDGE_PINCH_DIR, "resumed": True})


def _remove_tree(path: Path) -> None:
    import shutil

    if path.exists():
        shutil.rmtree(path)


@dataclass(frozen=True)
class _Outcome:
    value: Any
    summary: dict[str, Any]
    failure: StageFailure | None = None


# ------------------------------------------------------------------------------------ the stages
def _capture(env: Env, root: Path, folder: str = "capture", level: bool = False) -> tuple[Capture, dict] | StageFailure:
    try:
        cap = env.capture()
    except Exception as exc:  # a camera that does not answer is a failed stage, not a crash
        return StageFailure("capture" if folder == "capture" else "observation", "capture_failed", f"{type(exc).__name__}: {exc}")
    from zerodex.execution.support import settle_on_supports

    known = env.known_objects()
    save_capture(cap, root / folder, remove_stale=False)
    save_known_objects(known, root / folder)  # as estimated
    known, settled = settle_on_supports(known, level=level)
    summary = {"folder": folder, "views": list(cap.rig.names), "known_objects": [o.name for o in known],
               "settled_on_supports": [{"object": m.name, "support": m.support, "shift_m": m.shift_m,
                                         "tilt_deg": m.tilt_deg} for m in settled]}
    return (cap, tuple(known)), summary


def _ground(backend: Any, captured: tuple[Capture, Sequence[KnownObject]], instruction: str | None,
            settings: PipelineSettings, root: Path) -> tuple[Any, dict] | StageFailure:
    from zerodex.grounding.grounder import Grounder, GrounderConfig
    from zerodex.grounding.report import write_grounding_run

    cap, known = captured
    config = settings.grounder_config or GrounderConfig()
    if settings.grounding_method != "ours":  # a single-view RGB-D baseline: free points on its one view
        baseline_capture, no_depth = BASELINE_CAPTURES[settings.grounding_method]
        try:
            cap = baseline_capture(cap)
        except ZeroDexError as exc:
            return StageFailure("grounding", no_depth, str(exc))
        config = replace(config, mesh_aware=False)
    grounder = Grounder(backend, config)

    async def go():
        try:
            return await grounder.ground(cap, known, instruction)
        finally:
            await backend.aclose()

    try:
        result = asyncio.run(go())
    except Exception as exc:  # a VLM that errs or times out on every retry: the loop can retry
        return StageFailure("grounding", "vlm_error", f"{type(exc).__name__}: {exc}")
    vlm_doc = {"backend": backend.name, "model": backend.model, "simulated": backend.name == "sim",
               "label": ("simulated VLM " if backend.name == "sim" else "") + f"{backend.name} {backend.model}"}
    write_grounding_run(root / "grounding", result, cap, known, vlm_doc, remove_stale=False)
    grasp = result.keypoint("GRASP")
    summary = {"mode": result.mode, "manipulated_object": result.manipulated_object,
               "keypoints": {k.target.name: (None if k.point_world is None else k.point_world.tolist()) for k in result.keypoints},
               "failures": list(result.failures), "vlm_calls": result.vlm_calls}
    if result.manipulated_object is None or grasp is None or grasp.point_world is None:
        why = "; ".join(result.failures) or "no grasp point or no manipulated object"
        return _Outcome(result, summary, StageFailure("grounding", "no_grasp_point", why))
    return result, summary


def stereo_baseline_capture(cap: Capture) -> Capture:
    """The RGB-D baseline's input: the rig's first stereo pair's left camera alone, with the depth
    StereoSGBM computes from the pair (the capture's own depth images are not used)."""
    from zerodex.grounding.baseline_rgbd import stereo_depth_sgbm

    if not cap.rig.stereo_pairs:
        raise ExecutionError(f"{cap.source}: the rgbd_stereo baseline needs a stereo pair in the rig")
    pair = cap.rig.stereo_pairs[0]
    stereo = stereo_depth_sgbm(cap.images[pair.left], cap.images[pair.right], cap.rig[pair.left], cap.rig[pair.right])
    one = cap.subset([pair.left])
    return replace(one, depth={pair.left: stereo.depth_m.astype("float32")})


def exact_depth_baseline_capture(cap: Capture) -> Capture:
    """The exact-depth baseline's input: the stereo pair's left camera alone (the view the stereo
    baseline uses) with the capture's own depth image of it."""
    if not cap.rig.stereo_pairs:
        raise ExecutionError(f"{cap.source}: the rgbd_exact baseline uses the stereo pair's left camera; the rig has no pair")
    left = cap.rig.stereo_pairs[0].left
    if left not in cap.depth:
        raise ExecutionError(f"{cap.source}: the rgbd_exact baseline needs a depth image of {left!r}; the capture has none")
    return cap.subset([left])


#: Each single-view baseline's input from a capture, and the failure reason when it has none.
BASELINE_CAPTURES: dict[str, tuple[Callable[[Capture], Capture], str]] = {
    "rgbd_stereo": (stereo_baseline_capture, "no_stereo_depth"),
    "rgbd_exact": (exact_depth_baseline_capture, "no_depth"),
}


def _trajectory(grounding: Any, captured: tuple[Capture, Sequence[KnownObject]], store: Any,
                env: Env) -> tuple[Any, dict] | StageFailure:
    from zerodex.actions import NoTrajectory, object_trajectory

    _, known = captured
    traj = object_trajectory(grounding, known, store, base_world=env.T_world_base()[:3, 3])
    if isinstance(traj, NoTrajectory):
        return StageFailure("trajectory", traj.reason, traj.detail)
    summary = {"kind": traj.kind, "action": traj.action, "waypoints": int(len(traj.T_world_obj)), "dt_s": traj.dt_s,
               "binding_range": None if traj.binding_range is None else list(traj.binding_range),
               "phases": [list(p) for p in traj.phases], "release_at_end": traj.release_at_end,
               "length_mismatch_m": traj.length_mismatch_m, "end_error_m": traj.end_error_m, "notes": list(traj.notes),
               "start_world": traj.T_world_obj[0][:3, 3].tolist(), "end_world": traj.T_world_obj[-1][:3, 3].tolist()}
    return traj, summary


@dataclass(frozen=True, eq=False)
class RegionGeneration(GenerationResult):
    """The grasp stage's value: the `GenerationResult` on the region it ended on, which that
    region was (`region_source`: affordance_region, grasp_point_neighbourhood, similar_parts, top,
    whole_object) and the regions tried before it, each with its candidates and how many the arm
    prior and the touch rule left (`regions_tried`: (source, candidates, usable) each)."""

    region_source: str = "affordance_region"
    regions_tried: tuple[tuple[str, int, int], ...] = ()


def _generate(problem: Any, prior: Any, settings: PipelineSettings) -> Any:
    from zerodex.execution.grasp_input import grasp_scene
    from zerodex.grasp.generate import generate_grasps

    return generate_grasps(grasp_scene(problem), problem.region_points_obj, problem.region_normals_obj,
                           method=settings.grasp_method, num_validate=0, seed=settings.seed, pose_filter=prior.allows,
                           support=prior.support_plane(), approach_filter=prior.approach_free)


def _grasps(env: Env, grounding: Any, captured: tuple[Capture, Sequence[KnownObject]], traj: Any,
            settings: PipelineSettings) -> tuple[Any, dict] | StageFailure:
    """Grasps on the grounded region; when none is left that the arm can take (the arm prior with
    its reach over the whole object trajectory, the touch rule), on the wider regions of
    `grasp_input.wider_problems` in turn (the object's parts like the grounded one, the whole object)."""
    from zerodex.execution.grasp_input import arm_prior, grasp_problem, ranked_candidates, wider_problems

    _, known = captured
    obj = _known(known, grounding.manipulated_object)
    if settings.grasp_method == "edge_pinch":
        return _edge_pinch_grasps(env, obj, known, settings.edge_pinch)
    problem = grasp_problem(grounding, obj, settings.seed, dense=settings.region_points == "dense")
    prior = arm_prior(obj, known, env.T_world_base(), None if traj is None else traj.T_world_obj)
    support = prior.support_plane()
    tried: list[tuple[str, int, int]] = []
    queue = [problem]
    result = None
    errors: list[str] = []
    while queue:
        problem = queue.pop(0)
        try:
            result = _generate(problem, prior, settings)
        except GraspError as exc:  # a region the generators cannot use is a region without grasps
            errors.append(f"{problem.region_source}: {exc}")
            result = GenerationResult((), "none", 0, 0.0, 0.0, None)
        usable = len(ranked_candidates(result, settings.max_candidates, prior)) if result.grasps else 0
        tried.append((problem.region_source, len(result.grasps), usable))
        if usable:
            break
        if len(tried) == 1:
            queue = wider_problems(problem, obj, settings.seed)
    assert result is not None
    value = RegionGeneration(**{f.name: getattr(result, f.name) for f in fields(GenerationResult)},
                             region_source=problem.region_source, regions_tried=tuple(tried[:-1]))
    summary = {"object": obj.name, "region": problem.region_source, "region_points": int(len(problem.region_points_obj)),
               "regions_tried": [{"region": r, "candidates": n, "usable": u} for r, n, u in tried],
               "method_used": result.method_used, "candidates": len(result.grasps),
               "approach_rejected": result.approach_rejected, "generate_s": result.generate_s,
               "arm_prior": {"max_approach_up": prior.max_approach_up, "max_fingers_up": prior.max_fingers_up,
                             "table_top_z_m": prior.table_top_z_m, "reach_over_trajectory": prior.T_world_obj_traj is not None},
               "support_clearance_m": support.clearance_m, "errors": errors}
    if not result.grasps:
        why = f"; {'; '.join(errors)}" if errors else ""
        if result.approach_rejected:
            why += f"; {result.approach_rejected} dropped: the open hand's approach sweeps through the object"
        return _Outcome(value, summary, StageFailure("grasps", "no_grasp", "no grasp candidate the arm can take on any region "
                                                     f"({', '.join(r for r, _, _ in tried)}){why}"))
    return value, summary


def _edge_pinch_grasps(env: Env, obj: KnownObject, known: Sequence[KnownObject],
                       pinch_settings: Any = None) -> tuple[Any, dict] | StageFailure:
    """The edge pinches of `obj` (`grasp.edge_pinch`) on the table edge it overhangs the farther."""
    from zerodex.execution.grasp_input import known_object_scene
    from zerodex.grasp.edge_pinch import MIN_OVERHANG_M, EdgePinchSettings, edge_overhang, edge_pinch_grasps

    table = next((k for k in known if k.name == "table"), None)
    if table is None:
        return StageFailure("grasps", "no_grasp", "edge pinch: the known objects have no 'table'")
    t0 = time.perf_counter()
    edge = edge_overhang(obj.mesh_world(), table.mesh_world())
    grasps = edge_pinch_grasps(known_object_scene(obj), obj.T_world_obj, edge, env.T_world_base()[:2, 3],
                               pinch_settings or EdgePinchSettings())
    value = RegionGeneration(tuple(grasps), "edge_pinch", len(grasps), time.perf_counter() - t0, 0.0, None,
                             region_source="edge_overhang")
    summary = {"object": obj.name, "region": "edge_overhang", "method_used": "edge_pinch", "candidates": len(grasps),
               "edge_y_m": edge.edge_y_m, "past_edge_m": edge.past_m, "generate_s": value.generate_s,
               "grasps": [g.label for g in grasps]}
    if not grasps:
        return _Outcome(value, summary, StageFailure(
            "grasps", "no_grasp", f"edge pinch: {obj.name!r} overhangs the table's edge by {100 * edge.past_m:.1f} cm; no "
            f"column of it by {100 * MIN_OVERHANG_M:.1f} cm where the thumb and a finger close on it"))
    return value, summary


@dataclass(frozen=True)
class GraspChoice:
    """The motion stage's value: the selection (plan and rejected candidates) and the physics
    validation of each grasp checked, in the order they were checked."""

    selection: Any
    grasp: Any
    validations: tuple[tuple[str, Any], ...]

    @property
    def plan(self) -> Any:
        return self.selection.plan


def _motion(env: Env, values: dict[str, Any], settings: PipelineSettings) -> tuple[Any, dict] | StageFailure:
    """Grasps in rank order, each validated in physics (six axes) and, when it passes, planned by
    motion over the whole trajectory; the first that passes both is chosen. Up to
    `settings.num_validate` validations, at most `settings.num_validate_per_region` of them on one
    region. When no grasp of the grasp stage's region is left (each failing the validation or
    unreachable, colliding, at a joint limit..., or the region's share of validations spent) and
    validations remain, grasps are generated on the wider regions the grasp stage did not reach
    (`grasp_input.wider_problems`: the object's parts like the grounded one, then the whole object)
    and selected the same way; the summary lists every region tried. Validation first because it
    is the cheaper test by an order of magnitude and most rejected grasps fail it.

    When no grasp passed both, the grasps that failed the six-axis validation under one of its
    loads are checked, those that held under more of its loads first, against the loads of the
    object's own trajectory (`grasp.carry.validate_carry`, up to `settings.num_carry_validate`), and motion is
    planned for each that holds: a tool held by its handle far from its centre of mass may not
    resist its weight pushed sideways and still carry through every load its task puts on it."""
    from zerodex.execution.grasp_input import arm_prior, grasp_problem, grasp_scene, ranked_candidates, wider_problems
    from zerodex.execution.support import riders_of
    from zerodex.grasp import validate_grasp
    from zerodex.grasp.carry import validate_carry
    from zerodex.motion import ManipulationSettings, build_planning_model, select_grasp

    _, known = values["capture"]
    grounding, traj, generation = values["grounding"], values["trajectory"], values["grasps"]
    obj = _known(known, grounding.manipulated_object)
    model = build_planning_model(list(known), env.T_world_base(), supports=_supports(obj, known))
    riders = riders_of(obj.name, known)
    prior = arm_prior(obj, known, env.T_world_base(), traj.T_world_obj)
    q_start = env.robot_state().q_arm_rad
    rejected: list[dict[str, Any]] = []
    validations: list[tuple[str, Any]] = []
    checks: list[str] = []  # "six_axis" or "carry", one per validation
    loaded: list[tuple[Any, Any, str, int]] = []  # (candidate, grasp, region, axes held) failing under a load
    scene: list[Any] = []
    planned = [0]  # grasps motion was planned for
    t0 = time.perf_counter()
    budget = settings.motion_budget_s
    out_of_time = [False]

    made: list[Any] = []

    def primary() -> Any:
        """The grounded region's grasp problem (as the grasp stage made it), once: its object is
        the validation scene's, its region what `wider_problems` widens."""
        if not made:
            made.append(grasp_problem(grounding, obj, settings.seed, dense=settings.region_points == "dense"))
        return made[0]

    def time_left() -> float | None:
        return None if budget is None else budget - (time.perf_counter() - t0)

    def plan(candidates: list[Any]) -> Any:
        """`select_grasp` over `candidates` (their rejections recorded), within the time left."""
        selection = select_grasp(candidates, model, grounding.manipulated_object, traj.T_world_obj,
                                 traj.dt_s, q_start, ManipulationSettings(release_at_end=traj.release_at_end),
                                 settings.seed,
                                 binding_range=traj.binding_range, riders=riders,
                                 tool_contacts=frozenset(getattr(traj, "tool_contacts", ())),
                                 time_budget_s=time_left())
        planned[0] += len(selection.rejected) + int(selection.feasible)
        rejected.extend({"grasp": g.label, **why.to_json()} for g, why in selection.rejected)
        out_of_time[0] = out_of_time[0] or selection.out_of_time
        return selection

    def passes(candidate: Any, outcome: Any, check: str) -> bool:
        """Record `candidate`'s validation (`check`: six_axis or carry) and, when it failed, its
        rejection; whether it passed."""
        validations.append((candidate.label, outcome))
        checks.append(check)
        if not outcome.passed:
            what = "six-axis" if check == "six_axis" else check
            rejected.append({"grasp": candidate.label, "reason": f"validation:{outcome.reason}", "segment": "grasp",
                             "waypoint": 0, "detail": f"failed the {what} validation (motion not planned)"})
        return outcome.passed

    def select_among(pairs: list[tuple[Any, Any]], region: str) -> tuple[Any, Any]:
        """In rank order, each grasp validated first (a failure costs tens of milliseconds) and
        motion planned (hundreds) only for one that passed; the first that passes both is chosen."""
        if settings.num_validate == 0:  # no validation: the first arm-feasible grasp runs
            selection = plan([c for c, _ in pairs])
            return selection, next((g for c, g in pairs if c is selection.grasp), None) if selection.feasible else None
        selection = None
        spent_before = len(validations)
        for candidate, grasp in pairs:
            left = time_left()
            if left is not None and left <= 0:
                out_of_time[0] = True
                break
            if len(validations) >= settings.num_validate or \
                    len(validations) - spent_before >= settings.num_validate_per_region:
                break
            if not scene:
                scene.append(grasp_scene(primary()))
            outcome = validate_grasp(scene[0], grasp.T_obj_palm, grasp.q_grasp_rad, grasp.q_squeeze_rad)
            if not passes(candidate, outcome, "six_axis"):
                if outcome.failed_axis is not None:
                    loaded.append((candidate, grasp, region, len(outcome.axes) - 1))
                continue
            selection = plan([candidate])
            if selection.feasible:
                return selection, grasp.with_validation(outcome)
        return selection, None

    if generation.method_used == "edge_pinch":
        return _edge_pinch_motion(generation, plan, rejected, t0, budget, out_of_time)
    region = getattr(generation, "region_source", "affordance_region")
    before = {r for r, _, _ in getattr(generation, "regions_tried", ())} | {region}
    pairs = ranked_candidates(generation, settings.max_candidates, prior, power_hold_scale=settings.power_hold_scale)
    regions = [{"region": region, "candidates": len(pairs), "generated_in": "grasps"}]
    all_pairs = len(pairs)
    selection, chosen = select_among(pairs, region)
    wider: list[Any] | None = None
    while chosen is None and not (settings.num_validate and len(validations) >= settings.num_validate):
        if out_of_time[0] or (time_left() is not None and time_left() <= 0):
            out_of_time[0] = True
            break
        if wider is None:
            wider = [w for w in wider_problems(primary(), obj, settings.seed) if w.region_source not in before]
            dense = _dense_problem(grounding, obj, primary(), settings)
            if dense is not None:  # before the whole object: the grounded region's faces, not its vertices
                at = next((i for i, w in enumerate(wider) if w.region_source == "whole_object"), len(wider))
                wider.insert(at, dense)
        if not wider:
            break
        problem = wider.pop(0)
        try:
            extra = _generate(problem, prior, settings)
        except GraspError as exc:  # a region the generators cannot use gives no grasps
            regions.append({"region": problem.region_source, "candidates": 0, "generated_in": "motion", "error": str(exc)})
            continue
        pairs = ranked_candidates(extra, settings.max_candidates, prior, label_suffix="@" + problem.region_source,
                                  power_hold_scale=settings.power_hold_scale)
        regions.append({"region": problem.region_source, "candidates": len(pairs), "generated_in": "motion",
                        "generate_s": extra.generate_s})
        all_pairs += len(pairs)
        region = problem.region_source
        if pairs:
            selection, chosen = select_among(pairs, problem.region_source)
    if chosen is None and settings.num_validate:
        # the grasps that held under more of the six loads first (a kettle's wrap that failed at +fy,
        # the third, before a grasp that slid out at +fx, the first); ties in validation order
        loaded.sort(key=lambda item: -item[3])
        for candidate, grasp, where, _ in loaded[:settings.num_carry_validate]:
            left = time_left()
            if left is not None and left <= 0:
                out_of_time[0] = True
                break
            try:
                outcome = validate_carry(scene[0], grasp.T_obj_palm, grasp.q_grasp_rad, grasp.q_squeeze_rad,
                                         traj.T_world_obj, traj.dt_s)
            except GraspError as exc:  # a trajectory the check refuses (too long to simulate) ends the fallback
                rejected.append({"grasp": candidate.label, "reason": "validation:carry refused", "segment": "grasp",
                                 "waypoint": 0, "detail": str(exc)})
                break
            if not passes(candidate, outcome, "carry"):
                continue
            selection = plan([candidate])
            if selection.feasible:
                chosen, region = grasp.with_validation(outcome), where
                break
    carried = checks.count("carry")
    summary = {"feasible": chosen is not None, "candidates": all_pairs, "riders": sorted(riders),
               "grasp": None if chosen is None else selection.grasp.label,
               "region": None if chosen is None else region, "regions": regions, "rejected": rejected,
               "validations": [{"grasp": label, "check": check, "passed": v.passed, "reason": v.reason,
                                "failed_axis": v.failed_axis, "wall_s": v.wall_s}
                               for (label, v), check in zip(validations, checks)],
               "carry_validations": carried, "power_hold_scale": settings.power_hold_scale,
               "select_s": time.perf_counter() - t0, "motion_budget_s": budget, "out_of_time": out_of_time[0]}
    choice = GraspChoice(selection, chosen, tuple(validations))
    if chosen is None:
        reasons = _reason_counts(rejected)
        if not all_pairs:
            return _Outcome(choice, summary, StageFailure("motion", "no_grasp", "no usable grasp candidate"))
        spent = f" (the {budget:.0f} s budget ran out with candidates left)" if out_of_time[0] else ""
        if validations and not planned[0]:
            also = f" nor, of the {carried} checked, the carry validation" if carried else ""
            return _Outcome(choice, summary, StageFailure(
                "motion", "no_grasp", f"none of the {len(validations) - carried} grasps validated passed the six-axis "
                f"validation{also}{spent}"))
        motion_reasons = {k: v for k, v in reasons.items() if k != "validation"}
        reason = max(motion_reasons, key=motion_reasons.get) if motion_reasons else "no_candidates"
        return _Outcome(choice, summary, StageFailure("motion", reason, f"{len(rejected)} grasps rejected{spent}: {reasons}"))
    return choice, summary


def _edge_pinch_motion(generation: Any, plan: Callable[[list[Any]], Any], rejected: list[dict[str, Any]],
                       t0: float, budget: float | None, out_of_time: list[bool]) -> tuple[Any, dict] | _Outcome:
    """Motion for the edge pinches in rank order, without the six-axis validation: its scene has
    no table and no gravity, and there the squeeze turns a wrapper that the same pinch lifts off the
    table in physics (`grasp.edge_pinch`). `plan` records the rejections in `rejected` and sets
    `out_of_time[0]` when the budget ran out."""
    from zerodex.execution.grasp_input import ranked_candidates

    pairs = ranked_candidates(generation, len(generation.grasps), None)
    selection = plan([c for c, _ in pairs])
    chosen = next((g for c, g in pairs if c is selection.grasp), None) if selection.feasible else None
    summary = {"candidates": len(generation.grasps), "feasible": chosen is not None, "riders": [], "validations": [],
               "carry_validations": 0, "grasp": None if chosen is None else selection.grasp.label, "region": "edge_overhang" if chosen else None,
               "regions": [{"region": "edge_overhang", "candidates": len(pairs), "generated_in": "grasps"}],
               "rejected": rejected, "select_s": time.perf_counter() - t0, "motion_budget_s": budget,
               "out_of_time": out_of_time[0], "validation": "skipped: edge pinch"}
    choice = GraspChoice(selection, chosen, ())
    if chosen is None:
        reasons = _reason_counts(rejected)
        reason = max(reasons, key=reasons.get) if reasons else "no_grasp"
        return _Outcome(choice, summary, StageFailure("motion", reason, f"{len(rejected)} edge pinches rejected: {reasons}"))
    return choice, summary


def _reason_counts(rejected: Sequence[dict[str, Any]]) -> dict[str, int]:
    """How many rejections of each reason ("collision:link5/kettle" counts as "collision")."""
    counts: dict[str, int] = {}
    for r in rejected:
        key = r["reason"].split(":")[0]
        counts[key] = counts.get(key, 0) + 1
    return counts


def _dense_problem(grounding: Any, obj: KnownObject, primary: Any, settings: PipelineSettings) -> Any:
    """The grounded region as the vote's dense surface samples (`affordance_dense`) when the grasp
    stage took its vertices and the vote has samples, else None."""
    from zerodex.execution.grasp_input import GraspProblem, grasp_problem

    if settings.region_points != "vertices" or primary.region_source != "affordance_region":
        return None
    dense = grasp_problem(grounding, obj, settings.seed, dense=True)
    if dense.region_source != "affordance_region" or (
            len(dense.region_points_obj) == len(primary.region_points_obj)
            and np.allclose(dense.region_points_obj, primary.region_points_obj)):
        return None  # no samples: the same vertices
    return GraspProblem(dense.object, dense.region_points_obj, dense.region_normals_obj, "affordance_dense")


def _supports(obj: KnownObject, known: Sequence[KnownObject]) -> tuple[str, ...]:
    """The planning model's supports: the table, and the fixed object `obj` rests on when that is
    another (a stove under a wok): the hand may come as close to it as to the table, as the grasp
    stage's support plane (`ArmPrior.support_plane`) lets it."""
    from zerodex.execution.support import support_under
    from zerodex.motion import SUPPORT_NAMES

    under = support_under(obj.name, list(known))
    return SUPPORT_NAMES if under is None or under.name in SUPPORT_NAMES else (*SUPPORT_NAMES, under.name)


def _execute(env: Env, choice: GraspChoice, root: Path,
             settings: PipelineSettings) -> tuple[ExecutionReport, dict] | StageFailure:
    from zerodex.atomic import write_json_atomic
    from zerodex.execution.recovery import recover_after

    write_json_atomic(root / "motion_plan.json", choice.plan.to_json())
    report = env.execute(choice.plan.robot_trajectory())
    summary = {"completed": report.completed, "reason": report.reason, "failed_span": report.failed_span,
               "failed_at_s": report.failed_at_s, "detail": report.detail,
               "max_tracking_error_rad": report.max_tracking_error_rad, "hand_stalled": report.hand_stalled,
               "hand_fully_closed": report.hand_fully_closed, "duration_s": report.duration_s, "wall_s": report.wall_s,
               "artefacts": dict(report.artefacts)}
    if not report.completed:
        detail = report.detail
        back = recover_after(env, report, choice.plan.object_name, settings.seed) if settings.recover_after_failure else None
        if back is not None:
            summary["recovery"] = back.to_json()
            detail += "; then back home" if back.done else f"; not back home ({back.detail})"
        return _Outcome(report, summary, StageFailure("execution", report.reason or "unknown", detail))
    return report, summary


def _known(known: Sequence[KnownObject], name: str | None) -> KnownObject:
    for obj in known:
        if obj.name == name:
            return obj
    raise ExecutionError(f"pipeline: the grounded object {name!r} is not among the known objects "
                         f"({', '.join(o.name for o in known)})")

