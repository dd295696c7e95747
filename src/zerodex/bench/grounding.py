"""The grounding benchmark (`zerodex bench grounding`): ours with 2, 3 and 5 views, with and without
refinement, against the single-view RGB-D baseline (stereo and exact depth), over the scenario suite.

Per episode (scenario, seed) the scene is drawn, settled and rendered once with the default
5-camera rig; fewer views use subsets of that render: 2 = front_left + left, 3 = front_left,
front_right, left (the default 3-camera rig), 5 = + right, back. (The default 2-camera rig is
the stereo pair, a 10 cm baseline: a depth sensor, not a multi-view rig.) Every method is
answered by one simulated VLM per episode (seed = episode seed); its answers are seeded per
query and view, so a view gets the same answer whichever subset it is part of, and the
comparison between view counts is paired.

The baseline is single-view: it asks the plan and the reference points on the stereo pair's left
camera only (front_left, the camera a stereo RGB-D sensor would be), and lifts each point with
that camera's depth, from StereoSGBM on the pair (rgbd_stereo) or the renderer's exact depth
(rgbd_exact). Both variants use the same 2D answers, so they differ only in depth.

Wall time: the first `timed_episodes` episodes of each scenario are run again through
`LatencyBackend` at `latency_s` per call, with a `WaitClock` that measures the time during which
calls are in flight. At 1 s per call the run would take waiting / latency_s x 1 s + (wall -
waiting) (`metrics.wall_at_latency`): the waiting scales with the latency, the pipeline's own
computation between rounds does not. The sequential sum is calls x 1 s.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zerodex.bench.keypoint_truth import truth_target
from zerodex.bench.metrics import (
    collision_free,
    fraction,
    mean_or_none,
    median_or_none,
    placement_penetration_m,
    point_error_m,
    region_accuracy,
    wall_at_latency,
)
from zerodex.capture import Capture
from zerodex.errors import ZeroDexError
from zerodex.grounding.baseline_rgbd import lift_pixel_with_depth, stereo_depth_sgbm
from zerodex.grounding.errors import GroundingError
from zerodex.grounding.grounder import (
    Grounder,
    GrounderConfig,
    GroundingResult,
    scene_geometry,
)
from zerodex.grounding.refinement import PlacedShape, SceneGeometry
from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.errors import VLMError
from zerodex.vlm.latency import LatencyBackend
from zerodex.vlm.queries import (
    PointsAnswer,
    QueryImage,
    ReferencePointsQuery,
    RolesPlanAnswer,
    RolesPlanQuery,
    point_targets_from_plan,
)

DEFAULT_VIEWS = (2, 3, 5)
DEFAULT_EPISODES = 5
DEFAULT_LATENCY_S = 0.2
DEFAULT_TIMED_EPISODES = 1
AFFORDANCE_MODES = ("conditioned", "plan_only")
#: Client-side cap on calls in flight in the benchmark (the largest round, 5 views with plan-only
#: boxes and votes, stays below it, so rounds are never split by the cap).
BENCH_MAX_CONCURRENCY = 32
#: Rig size the scenes are rendered with; smaller view counts use subsets of it.
FULL_RIG_CAMERAS = 5
#: The 2-view subset: the stereo-left camera and the left side view. The default 2-camera rig is
#: the stereo pair itself, whose 10 cm baseline (about 6 degrees between rays at the table) makes
#: it a depth sensor rather than a multi-view rig; the benchmark's stereo baseline covers it.
TWO_VIEWS = ("front_left", "left")
METHODS = ("rgbd_stereo", "rgbd_exact", "ours")

ProgressFn = Callable[[int, int, str], None]


# ---------------------------------------------------------------------------- samples
@dataclass
class Sample:
    """One method's outcome on one episode (errors in metres, None where the point failed or does not apply)."""

    method: str
    views: int
    refine: bool
    scenario: str
    seed: int
    mode: str
    grasp_err_m: float | None = None
    apply_err_m: float | None = None
    place_err_m: float | None = None
    penetration_m: float | None = None
    keypoints: int = 0
    triangulated: int = 0
    voted: int = 0
    failed: int = 0
    vlm_calls: int = 0
    rounds: int = 0
    compute_s: float = 0.0
    wall_1s: float | None = None
    failures: tuple[str, ...] = ()


@dataclass
class AffordanceSample:
    """One affordance variant on one episode: region accuracy and cost."""

    mode: str
    views: int
    scenario: str
    seed: int
    centroid_err_m: float | None
    on_part_frac: float | None
    region_vertices: int
    failure: str | None
    right_object: bool
    vlm_calls: int
    rounds: int
    compute_s: float
    wall_1s: float | None = None


@dataclass
class GroundingBenchReport:
    profile: str
    episodes: int
    scenarios: tuple[str, ...]
    views: tuple[int, ...]
    latency_s: float
    timed_episodes: int
    default_affordance: str
    samples: list[Sample] = field(default_factory=list)
    affordance: list[AffordanceSample] = field(default_factory=list)
    view_sets: dict[int, tuple[str, ...]] = field(default_factory=dict)
    stereo_view: str = ""
    elapsed_s: float = 0.0
    #: view count -> triangulation_floor at the profile's pointing noise
    noise_floor: dict[int, dict[str, float | None]] = field(default_factory=dict)
    sigma_px: float = 0.0


# ---------------------------------------------------------------------------- running
def view_sets(views: Sequence[int]) -> dict[int, tuple[str, ...]]:
    """View count -> camera names (module docstring): 2 = front_left + left, otherwise the first n
    cameras of the default rig (3 = front_left, front_right, left; 5 = + right, back)."""
    from zerodex.sim.cameras import default_rig

    if not views:
        raise ZeroDexError(f"bench grounding: --views needs at least one view count (2 to {FULL_RIG_CAMERAS})")
    full = default_rig(n_cameras=FULL_RIG_CAMERAS).names
    out = {}
    for n in views:
        if not 2 <= int(n) <= FULL_RIG_CAMERAS:
            raise ZeroDexError(f"bench grounding: --views entries must be 2 to {FULL_RIG_CAMERAS}, got {n}")
        out[int(n)] = TWO_VIEWS if int(n) == 2 else tuple(full[: int(n)])
    return out


def run_grounding_bench(
    scenarios: Sequence[str] | None = None,
    episodes: int = DEFAULT_EPISODES,
    views: Sequence[int] = DEFAULT_VIEWS,
    profile: str = "default",
    latency_s: float = DEFAULT_LATENCY_S,
    timed_episodes: int = DEFAULT_TIMED_EPISODES,
    first_seed: int = 0,
    progress: ProgressFn | None = None,
) -> GroundingBenchReport:
    """Run every scenario for `episodes` seeds (first_seed, first_seed + 1, ...); see the module docstring."""
    from zerodex.sim.scenarios import get_scenario, list_scenarios

    names = tuple(scenarios) if scenarios else tuple(list_scenarios())
    for name in names:
        get_scenario(name)  # unknown names fail here, listing the known ones
    if episodes < 1:
        raise ZeroDexError(f"bench grounding: --episodes must be at least 1, got {episodes}")
    if not latency_s > 0:
        raise ZeroDexError(f"bench grounding: --latency-s must be positive, got {latency_s}")
    vsets = view_sets(sorted({int(v) for v in views}))
    default_mode = GrounderConfig().affordance
    report = GroundingBenchReport(
        profile=profile,
        episodes=episodes,
        scenarios=names,
        views=tuple(vsets),
        latency_s=latency_s,
        timed_episodes=timed_episodes,
        default_affordance=default_mode,
        view_sets=vsets,
    )
    t_start = time.perf_counter()
    total = len(names) * episodes
    done = 0
    for name in names:
        for k in range(episodes):
            seed = first_seed + k
            if progress is not None:
                progress(done, total, f"{name} seed {seed}")
            samples, aff, stereo_view = run_episode(
                name, seed, vsets, profile, latency_s=latency_s, timed=k < timed_episodes, default_mode=default_mode
            )
            report.samples.extend(samples)
            report.affordance.extend(aff)
            report.stereo_view = stereo_view
            done += 1
    from zerodex.sim.cameras import DEFAULT_HEIGHT, DEFAULT_WIDTH
    from zerodex.sim.sim_vlm.profile import load_profile

    report.sigma_px = load_profile(profile).point_sigma_px(DEFAULT_WIDTH, DEFAULT_HEIGHT)
    report.noise_floor = {n: triangulation_floor(names_n, report.sigma_px) for n, names_n in vsets.items()}
    if progress is not None:
        progress(done, total, "done")
    report.elapsed_s = time.perf_counter() - t_start
    return report


def run_episode(
    scenario: str,
    seed: int,
    vsets: dict[int, tuple[str, ...]],
    profile: str,
    *,
    latency_s: float,
    timed: bool,
    default_mode: str,
) -> tuple[list[Sample], list[AffordanceSample], str]:
    """All methods on one scene; returns the samples, the affordance samples and the baseline's view."""
    from zerodex.sim.known import known_objects_from_scene
    from zerodex.sim.scene import make_scene
    from zerodex.sim.sim_vlm.from_world import truth_from_ground_truth

    scene = make_scene(scenario, seed, n_cameras=FULL_RIG_CAMERAS)
    try:
        rendered = scene.render()
        gt = scene.ground_truth(rendered)
        truth = truth_from_ground_truth(gt, scene.rig, scene.scenario.spec, success=scene.success())
        known = known_objects_from_scene(scene)
        capture = Capture(
            rig=scene.rig,
            images={n: v.rgb for n, v in rendered.items()},
            depth={n: v.depth_m for n, v in rendered.items() if v.depth_m is not None},
            instruction=scene.instruction,
            source=f"<sim {scenario} seed {seed}>",
        )
        ev = _Evaluation.of(scene, gt, truth, known)
    except BaseException:
        scene.close()
        raise
    scene.close()

    def backend(latency: float | None) -> VLMBackend:
        from zerodex.sim.sim_vlm import SimulatedVLM

        vlm = SimulatedVLM(truth, profile=profile, seed=seed, max_concurrency=BENCH_MAX_CONCURRENCY)
        return vlm if latency is None else LatencyBackend(vlm, latency, max_concurrency=BENCH_MAX_CONCURRENCY)

    samples: list[Sample] = []
    aff_samples: list[AffordanceSample] = []
    for n, names in vsets.items():
        sub = _subset(capture, names)
        for mode in AFFORDANCE_MODES:
            cfg = GrounderConfig(affordance=mode, refine=True)  # type: ignore[arg-type]
            t0 = time.perf_counter()
            result = Grounder(backend(None), cfg).ground_sync(sub, known)
            compute = time.perf_counter() - t0
            wall_1s = None
            if timed:
                clock = WaitClock(backend(latency_s))
                t0 = time.perf_counter()
                Grounder(clock, cfg).ground_sync(sub, known)
                wall_1s = wall_at_latency(time.perf_counter() - t0, clock.waiting_s, latency_s)
            aff_samples.append(ev.affordance_sample(result, mode, n, seed, compute, wall_1s))
            if mode == default_mode:
                for refine in (False, True):
                    samples.append(ev.ours_sample(result, n, refine, seed, compute, wall_1s))
    stereo_left = capture.rig.stereo_pairs[0].left
    samples.extend(_baseline_samples(capture, ev, backend, stereo_left, seed, latency_s if timed else None))
    return samples, aff_samples, stereo_left


def _subset(capture: Capture, names: tuple[str, ...]) -> Capture:
    return Capture(
        rig=capture.rig.subset(names),
        images={n: capture.images[n] for n in names},
        depth={n: capture.depth[n] for n in names if n in capture.depth},
        instruction=capture.instruction,
        source=capture.source,
    )


class WaitClock(VLMBackend):
    """Wraps a backend and measures the time during which at least one call is in flight.

    `waiting_s` is the length of the union of the calls' intervals: the part of a run's wall time
    spent waiting on the VLM (latency, plus the simulated model's own answering time), as opposed
    to the pipeline's computation between rounds.
    """

    def __init__(self, inner: VLMBackend) -> None:
        super().__init__(model=inner.model, max_concurrency=inner.max_concurrency)
        self.inner = inner
        self.name = inner.name  # type: ignore[misc]
        self.waiting_s = 0.0
        self._in_flight = 0
        self._since = 0.0

    async def respond(self, query):  # type: ignore[override]
        if self._in_flight == 0:
            self._since = time.perf_counter()
        self._in_flight += 1
        try:
            return await self.inner.respond(query)
        finally:
            self._in_flight -= 1
            if self._in_flight == 0:
                self.waiting_s += time.perf_counter() - self._since

    def settings(self) -> dict[str, Any]:
        return self.inner.settings()


def triangulation_floor(
    view_names: Sequence[str], sigma_px: float, n_points: int = 300, seed: int = 0
) -> dict[str, float | None]:
    """The error our lift cannot go below with a given pointing noise, on the benchmark's rig.

    Points are drawn uniformly on the workspace (x -0.05..0.20 m, y -0.25..0.25 m, z 0.80 m,
    where scenario objects stand); every view answers each point's exact projection plus
    isotropic Gaussian noise of `sigma_px` per coordinate (the simulated VLM's pointing noise, no
    occlusion, no confusion, no part-centre offsets), and the robust lift runs with the Grounder's
    default acceptance rule. Returns the mean and median error (cm) of the accepted points and the
    accepted fraction.
    """
    from zerodex.geometry.robust_lift import accepted, robust_lift
    from zerodex.sim.cameras import default_rig

    cfg = GrounderConfig()
    rig = default_rig(n_cameras=FULL_RIG_CAMERAS).subset(tuple(view_names))
    rng = np.random.default_rng(seed)
    errors = []
    n_accepted = 0
    for _ in range(n_points):
        point = np.array([rng.uniform(-0.05, 0.20), rng.uniform(-0.25, 0.25), 0.80])
        obs = {cam.name: cam.project(point[None, :]).uv_px[0] + rng.standard_normal(2) * sigma_px for cam in rig}
        lift = robust_lift(rig, obs, epsilon_px=cfg.epsilon_px)
        if accepted(lift, cfg.tau_frac, getattr(cfg, "min_triangulation_angle_deg", 0.0)):
            n_accepted += 1
            errors.append(float(np.linalg.norm(np.asarray(lift.point_world) - point)))
    return {
        "mean_cm": _cm(mean_or_none(errors)),
        "median_cm": _cm(median_or_none(errors)),
        "accepted_frac": n_accepted / n_points,
    }


# ---------------------------------------------------------------------------- evaluation
@dataclass(frozen=True, eq=False)
class _Evaluation:
    """Ground truth of one episode for scoring: targets, the manipulated object, its part labels."""

    scenario: str
    mode: str
    manipulated: str
    grasp_world: np.ndarray
    apply_world: np.ndarray | None
    place_world: np.ndarray | None
    scene_geometry: SceneGeometry
    shape: PlacedShape
    vertices_world: np.ndarray
    on_grasp_part: np.ndarray

    @staticmethod
    def of(scene, gt, truth, known) -> _Evaluation:
        task = truth.task
        mode = scene.scenario.spec.mode
        manip = task.manipulated
        targets = gt.targets_world
        grasp = np.asarray(targets[truth_target("GRASP", targets)], dtype=np.float64)
        apply_pt = place = None
        if mode == "tool":
            apply_pt = np.asarray(targets[truth_target("APPLY_ACTION", targets)], dtype=np.float64)
        else:
            place = np.asarray(targets[truth_target("WAYPOINT", targets)], dtype=np.float64)
        obj = gt.objects[manip]
        model = obj.model
        mesh = model.mesh_obj()
        piece_of_face = np.asarray(mesh.face_attributes["piece_index"], dtype=np.int64)
        grasp_pieces = np.zeros(len(model.pieces), dtype=bool)
        grasp_pieces[list(model.piece_indices(task.grasp_part or "grasp"))] = True
        on_part = np.zeros(len(mesh.vertices), dtype=bool)
        faces = np.asarray(mesh.faces)
        on_part[faces[grasp_pieces[piece_of_face]].ravel()] = True
        known_manip = next(k for k in known if k.name == manip)
        mesh_world = known_manip.mesh_world()
        return _Evaluation(
            scenario=scene.name,
            mode=mode,
            manipulated=manip,
            grasp_world=grasp,
            apply_world=apply_pt,
            place_world=place,
            scene_geometry=scene_geometry(known, exclude=(manip,)),
            shape=PlacedShape.from_mesh(mesh_world, anchor="bottom_centre"),
            vertices_world=np.asarray(mesh_world.vertices, dtype=np.float64),
            on_grasp_part=on_part,
        )

    def placement_penetration(self, point_world: np.ndarray | None) -> float | None:
        """Penetration of the manipulated object placed with its bottom centre at the placement point
        (the WAYPOINT that RELEASE follows, pick mode); None without a point or in tool mode, whose
        plans end in HOLD at the apply point and have no placement."""
        if point_world is None or self.mode == "tool":
            return None
        return placement_penetration_m(self.shape, point_world, self.scene_geometry)

    def ours_sample(self, result: GroundingResult, views: int, refine: bool, seed: int, compute: float, wall_1s: float | None) -> Sample:
        grasp = result.keypoint("GRASP")
        target_label = "APPLY_ACTION" if self.mode == "tool" else "WAYPOINT"
        kp = result.keypoint(target_label)
        point = None
        if kp is not None and kp.point_world is not None:
            point = result.refined_point(kp.target.name) if refine else kp.point_world
        s = Sample("ours", views, refine, self.scenario, seed, self.mode)
        s.grasp_err_m = point_error_m(None if grasp is None else grasp.point_world, self.grasp_world)
        if self.mode == "tool":
            s.apply_err_m = point_error_m(point, self.apply_world)  # type: ignore[arg-type]
        else:
            s.place_err_m = point_error_m(point, self.place_world)  # type: ignore[arg-type]
        s.penetration_m = self.placement_penetration(point)
        s.keypoints = len(result.keypoints)
        s.triangulated = sum(k.method == "triangulation" for k in result.keypoints)
        s.voted = sum(k.method == "ray_voting" for k in result.keypoints)
        s.failed = sum(k.method == "failed" for k in result.keypoints)
        s.vlm_calls = result.vlm_calls
        s.rounds = len(result.rounds)
        s.compute_s = compute
        s.wall_1s = wall_1s
        s.failures = tuple(result.failures)
        return s

    def affordance_sample(self, result: GroundingResult, mode: str, views: int, seed: int, compute: float, wall_1s: float | None) -> AffordanceSample:
        aff = result.affordance
        region = None if aff is None else aff.region
        right = result.manipulated_object == self.manipulated
        centroid_err = on_part = None
        n_vertices = 0
        failure = None if aff is None else aff.failure
        if region is not None:
            n_vertices = len(region.vertex_indices)
            if right:
                centroid_err, on_part = region_accuracy(
                    region.vertex_indices, self.vertices_world, self.on_grasp_part, self.grasp_world, region.centroid_world
                )
            else:
                centroid_err = point_error_m(region.centroid_world, self.grasp_world)
                on_part = 0.0
        elif failure is None:
            failure = "no affordance result"
        return AffordanceSample(
            mode, views, self.scenario, seed, centroid_err, on_part, n_vertices, failure, right,
            result.vlm_calls, len(result.rounds), compute, wall_1s,
        )


def _baseline_samples(
    capture: Capture,
    ev: _Evaluation,
    backend: Callable[[float | None], VLMBackend],
    view: str,
    seed: int,
    latency_s: float | None,
) -> list[Sample]:
    """rgbd_stereo and rgbd_exact on `view` (the stereo pair's left camera): one plan query and one
    reference-points query on that view alone, each point lifted with that view's depth."""
    rig = capture.rig
    pair = rig.stereo_pairs[0]
    image = QueryImage(view, pixels=capture.images[view])

    async def ask(vlm: VLMBackend) -> tuple[RolesPlanAnswer, PointsAnswer | None, int]:
        plan = await vlm.ask(RolesPlanQuery(instruction=capture.instruction, images=(image,)))
        assert isinstance(plan, RolesPlanAnswer)
        targets = point_targets_from_plan(plan)
        if not targets:
            return plan, None, 1
        pts = await vlm.ask(ReferencePointsQuery(instruction=capture.instruction, images=(image,), targets=targets))
        assert isinstance(pts, PointsAnswer)
        return plan, pts, 2

    t0 = time.perf_counter()
    failures: list[str] = []
    try:
        plan, points, calls = asyncio.run(ask(backend(None)))
    except VLMError as exc:
        plan, points, calls = None, None, 2
        failures.append(f"baseline plan/points failed: {exc}")
    ask_s = time.perf_counter() - t0
    wall_1s_ask = None
    if latency_s is not None and plan is not None:
        clock = WaitClock(backend(latency_s))
        t0 = time.perf_counter()
        asyncio.run(ask(clock))
        wall_1s_ask = wall_at_latency(time.perf_counter() - t0, clock.waiting_s, latency_s)

    t0 = time.perf_counter()
    depth_exact = capture.depth.get(view)
    stereo = stereo_depth_sgbm(capture.images[pair.left], capture.images[pair.right], rig[pair.left], rig[pair.right])
    stereo_s = time.perf_counter() - t0
    out = []
    for method, depth, extra_s in (("rgbd_stereo", stereo.depth_m, stereo_s), ("rgbd_exact", depth_exact, 0.0)):
        s = Sample(method, 1, False, ev.scenario, seed, ev.mode)
        own_failures: list[str] = []
        lifted: dict[str, np.ndarray | None] = {}
        labels: dict[str, str] = {}
        if points is not None and plan is not None:
            by_name = points.by_name()
            for target in point_targets_from_plan(plan):
                labels[target.label] = target.name
                yx = by_name.get(target.name)
                if yx is None or depth is None:
                    lifted[target.name] = None
                    continue
                uv = rig[view].yx_1000_to_pixels(np.asarray(yx, dtype=np.float64).reshape(1, 2))[0]
                try:
                    lifted[target.name] = lift_pixel_with_depth(rig[view], uv, depth, method=method).point_world
                except GroundingError as exc:
                    lifted[target.name] = None
                    own_failures.append(f"{method} {target.name}: {exc}")

        def get(label: str, lifted=lifted, labels=labels) -> np.ndarray | None:
            return lifted.get(labels[label]) if label in labels else None

        s.grasp_err_m = point_error_m(get("GRASP"), ev.grasp_world)
        point = get("APPLY_ACTION" if ev.mode == "tool" else "WAYPOINT")
        if ev.mode == "tool":
            s.apply_err_m = point_error_m(point, ev.apply_world)  # type: ignore[arg-type]
        else:
            s.place_err_m = point_error_m(point, ev.place_world)  # type: ignore[arg-type]
        s.penetration_m = ev.placement_penetration(point)
        s.keypoints = len(lifted)
        s.failed = sum(v is None for v in lifted.values())
        s.vlm_calls = calls
        s.rounds = calls
        s.compute_s = ask_s + extra_s
        if wall_1s_ask is not None:
            s.wall_1s = wall_1s_ask + extra_s
        s.failures = tuple(failures + own_failures)
        out.append(s)
    return out


# ---------------------------------------------------------------------------- aggregation
ROW_KEYS = (
    "method", "views", "refine", "scenario", "L_grasp_cm_mean", "L_grasp_cm_median", "L_apply_cm_mean",
    "L_place_cm_mean", "phi_m_mm_mean", "collision_free_frac", "triangulation_accepted_frac",
    "vlm_calls_per_subtask", "wall_s_per_subtask", "sequential_s_per_subtask",
)


def _cm(v: float | None) -> float | None:
    return None if v is None else 100.0 * v


def _row(samples: list[Sample], scenario: str) -> tuple[dict[str, Any], dict[str, Any]]:
    s0 = samples[0]
    pens = [s.penetration_m for s in samples if s.penetration_m is not None]
    kps = sum(s.keypoints for s in samples)
    walls = [s.wall_1s for s in samples if s.wall_1s is not None]
    row = {
        "method": s0.method,
        "views": s0.views,
        "refine": s0.refine,
        "scenario": scenario,
        "L_grasp_cm_mean": _cm(mean_or_none(s.grasp_err_m for s in samples)),
        "L_grasp_cm_median": _cm(median_or_none(s.grasp_err_m for s in samples)),
        "L_apply_cm_mean": _cm(mean_or_none(s.apply_err_m for s in samples if s.mode == "tool")),
        "L_place_cm_mean": _cm(mean_or_none(s.place_err_m for s in samples if s.mode == "pick")),
        "phi_m_mm_mean": None if not pens else 1000.0 * float(np.mean(pens)),
        "collision_free_frac": fraction(collision_free(p) for p in pens),
        "triangulation_accepted_frac": (sum(s.triangulated for s in samples) / kps) if kps else 0.0,
        "vlm_calls_per_subtask": float(np.mean([s.vlm_calls for s in samples])),
        "wall_s_per_subtask": float(np.mean(walls)) if walls else None,
        "sequential_s_per_subtask": float(np.mean([s.vlm_calls for s in samples])) * 1.0,
    }
    detail = {
        "method": s0.method,
        "views": s0.views,
        "refine": s0.refine,
        "scenario": scenario,
        "episodes": len(samples),
        "grasp_failures": sum(s.grasp_err_m is None for s in samples),
        "apply_failures": sum(s.apply_err_m is None for s in samples if s.mode == "tool"),
        "place_failures": sum(s.place_err_m is None for s in samples if s.mode == "pick"),
        "placements_scored": len(pens),
        "keypoints": kps,
        "ray_voting_frac": (sum(s.voted for s in samples) / kps) if kps else 0.0,
        "failed_keypoint_frac": (sum(s.failed for s in samples) / kps) if kps else 0.0,
        "rounds_per_subtask": float(np.mean([s.rounds for s in samples])),
        "compute_s_per_subtask": float(np.mean([s.compute_s for s in samples])),
        "timed_runs": len(walls),
    }
    return row, detail


def _group_keys(samples: list[Sample]) -> list[tuple[str, int, bool]]:
    order = {m: i for i, m in enumerate(METHODS)}
    keys = sorted({(s.method, s.views, s.refine) for s in samples}, key=lambda k: (order[k[0]], k[1], k[2]))
    return keys


def report_rows(report: GroundingBenchReport) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(results, details): rows for every method x views x refine, for "all" and each scenario."""
    rows, details = [], []
    for scenario in ("all", *report.scenarios):
        for key in _group_keys(report.samples):
            group = [s for s in report.samples if (s.method, s.views, s.refine) == key and (scenario == "all" or s.scenario == scenario)]
            if not group:
                continue
            row, detail = _row(group, scenario)
            rows.append(row)
            details.append(detail)
    return rows, details


def affordance_rows(report: GroundingBenchReport) -> list[dict[str, Any]]:
    """Both affordance variants per view count, over all episodes."""
    out = []
    for n in report.views:
        for mode in AFFORDANCE_MODES:
            group = [a for a in report.affordance if a.views == n and a.mode == mode]
            if not group:
                continue
            walls = [a.wall_1s for a in group if a.wall_1s is not None]
            out.append(
                {
                    "mode": mode,
                    "views": n,
                    "episodes": len(group),
                    "region_found_frac": fraction(a.centroid_err_m is not None for a in group),
                    "right_object_frac": fraction(a.right_object for a in group),
                    "centroid_to_grasp_part_cm_mean": _cm(mean_or_none(a.centroid_err_m for a in group)),
                    "centroid_to_grasp_part_cm_median": _cm(median_or_none(a.centroid_err_m for a in group)),
                    "vertices_on_grasp_part_frac_mean": mean_or_none(a.on_part_frac for a in group),
                    "region_vertices_mean": float(np.mean([a.region_vertices for a in group])),
                    "vlm_calls_per_subtask": float(np.mean([a.vlm_calls for a in group])),
                    "rounds_per_subtask": float(np.mean([a.rounds for a in group])),
                    "wall_s_per_subtask": float(np.mean(walls)) if walls else None,
                    "default": mode == report.default_affordance,
                }
            )
    return out


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return round(v, 4) if np.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def report_to_json(report: GroundingBenchReport, machine: dict[str, Any]) -> dict[str, Any]:
    """The benchmark's JSON object: the promised keys, then affordance, details, setup and machine."""
    rows, details = report_rows(report)
    return _clean(
        {
            "vlm": f"sim:{report.profile}",
            "episodes": report.episodes,
            "results": rows,
            "affordance": affordance_rows(report),
            "details": details,
            "noise_floor": {
                "sigma_px": report.sigma_px,
                "rule": "robust lift of exact projections + Gaussian noise on the workspace, every view answering (triangulation_floor)",
                "by_views": {str(n): f for n, f in report.noise_floor.items()},
            },
            "setup": setup_dict(report),
            "machine": machine,
        }
    )


def setup_dict(report: GroundingBenchReport) -> dict[str, Any]:
    return {
        "scenarios": list(report.scenarios),
        "seeds": f"0..{report.episodes - 1} per scenario (scene and simulated-VLM seed)",
        "view_sets": {str(n): list(v) for n, v in report.view_sets.items()},
        "baseline_view": report.stereo_view,
        "latency_used_s": report.latency_s,
        "timed_episodes_per_scenario": min(report.timed_episodes, report.episodes),
        "wall_time_rule": "wall at 1 s/call = waiting / latency_used + (wall - waiting), waiting = time with calls in flight, measured in the timed run",
        "max_concurrency": BENCH_MAX_CONCURRENCY,
        "default_affordance": report.default_affordance,
        "collision_free_tolerance_mm": 1.0,
        "elapsed_s": report.elapsed_s,
    }


# ---------------------------------------------------------------------------- human output
def _f(v: float | None, fmt: str = "{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def report_table(report: GroundingBenchReport):
    """A rich table like the paper's Table 3, over all scenarios."""
    from rich.table import Table

    rows, details = report_rows(report)
    t = Table(title=f"Grounding benchmark (sim:{report.profile}, {report.episodes} episode(s) x {len(report.scenarios)} scenario(s))")
    for col in ("method", "views", "refine", "L_grasp cm", "median", "L_apply cm", "L_place cm", "phi_m mm", "coll-free",
                "triang.", "fail", "calls", "wall s", "seq. s"):
        t.add_column(col, justify="left" if col == "method" else "right", no_wrap=col == "method")
    for row, d in zip(rows, details):
        if row["scenario"] != "all":
            continue
        t.add_row(
            row["method"], str(row["views"]), "yes" if row["refine"] else "no",
            _f(row["L_grasp_cm_mean"]), _f(row["L_grasp_cm_median"]), _f(row["L_apply_cm_mean"]), _f(row["L_place_cm_mean"]),
            _f(row["phi_m_mm_mean"], "{:.1f}"), _f(row["collision_free_frac"], "{:.0%}"),
            _f(row["triangulation_accepted_frac"], "{:.0%}") if row["method"] == "ours" else "-",
            f"{d['grasp_failures']}/{d['apply_failures'] + d['place_failures']}",
            _f(row["vlm_calls_per_subtask"], "{:.1f}"), _f(row["wall_s_per_subtask"]), _f(row["sequential_s_per_subtask"], "{:.1f}"),
        )
    return t


def scenario_table(report: GroundingBenchReport):
    """L_grasp mean (cm) per scenario and method (refine rows omitted: refinement does not move grasps)."""
    from rich.table import Table

    rows, _ = report_rows(report)
    keys = [(m, v) for (m, v, r) in _group_keys(report.samples) if not r]
    t = Table(title="L_grasp mean (cm) per scenario; L_apply / L_place in brackets")
    t.add_column("scenario", no_wrap=True)
    for m, v in keys:
        t.add_column(f"{m} {v}v" if m == "ours" else m, justify="right")
    for scenario in report.scenarios:
        cells = []
        for m, v in keys:
            row = next((r for r in rows if r["scenario"] == scenario and r["method"] == m and r["views"] == v and not r["refine"]), None)
            if row is None:
                cells.append("-")
                continue
            second = row["L_apply_cm_mean"] if row["L_apply_cm_mean"] is not None else row["L_place_cm_mean"]
            cells.append(f"{_f(row['L_grasp_cm_mean'])} ({_f(second)})")
        t.add_row(scenario, *cells)
    return t


def affordance_table(report: GroundingBenchReport):
    from rich.table import Table

    t = Table(title="Affordance region: boxes conditioned on the lifted grasp point vs from the plan alone")
    for col in ("variant", "views", "found", "right obj.", "centroid-part cm", "median", "on part", "vertices", "calls", "rounds", "wall s"):
        t.add_column(col, justify="left" if col == "variant" else "right", no_wrap=col == "variant")
    for a in affordance_rows(report):
        t.add_row(
            a["mode"] + (" (default)" if a["default"] else ""), str(a["views"]), _f(a["region_found_frac"], "{:.0%}"),
            _f(a["right_object_frac"], "{:.0%}"), _f(a["centroid_to_grasp_part_cm_mean"]), _f(a["centroid_to_grasp_part_cm_median"]),
            _f(a["vertices_on_grasp_part_frac_mean"], "{:.0%}"), _f(a["region_vertices_mean"], "{:.0f}"),
            _f(a["vlm_calls_per_subtask"], "{:.1f}"), _f(a["rounds_per_subtask"], "{:.2f}"), _f(a["wall_s_per_subtask"]),
        )
    return t


def footer_lines(report: GroundingBenchReport) -> list[str]:
    s = setup_dict(report)
    views = "; ".join(f"{n} = {', '.join(v)}" for n, v in report.view_sets.items())
    return [
        "note: the VLM is simulated (a seeded noise model answering from simulator ground truth, not a VLM).",
        f"views: {views}; baselines use one view, {report.stereo_view} (the stereo pair's left camera), its plan and points.",
        (f"wall s: per subtask at 1 s per call, from {s['timed_episodes_per_scenario']} timed episode(s) per scenario at "
        f"{report.latency_s:g} s per call: waiting / {report.latency_s:g} + computation (waiting = time with calls in flight); seq. s = calls x 1 s; "
        f"client cap {BENCH_MAX_CONCURRENCY} calls in flight."),
        "noise floor of the lift at the profile's pointing noise ("
        + f"{report.sigma_px:g} px, every view answering, no occlusion): "
        + ", ".join(f"{n} views {_f(f['mean_cm'])} cm mean / {_f(f['median_cm'])} median" for n, f in report.noise_floor.items())
        + ".",
        ("fail: episodes whose grasp / apply-or-place point failed (no lift, or no valid depth), excluded from the means; phi_m and "
         "coll.-free: the manipulated object at the placement (WAYPOINT before RELEASE, pick tasks), collision free at <= 1 mm; "
         "refine=no rows score the lifted points of the same runs."),
    ]


def summary_line(report: GroundingBenchReport) -> str:
    rows, _ = report_rows(report)

    def get(method: str, views: int, refine: bool, key: str, scenario: str = "all") -> float | None:
        r = next((r for r in rows if r["method"] == method and r["views"] == views and r["refine"] == refine and r["scenario"] == scenario), None)
        return None if r is None else r[key]

    parts = []
    if 3 in report.views:
        parts.append(f"ours 3 views L_grasp {_f(get('ours', 3, True, 'L_grasp_cm_mean'))} cm vs stereo RGB-D {_f(get('rgbd_stereo', 1, False, 'L_grasp_cm_mean'))} cm")
    top = max(report.views)
    parts.append(f"collision free with refinement ({top} views) {_f(get('ours', top, True, 'collision_free_frac'), '{:.0%}')}")
    parts.append(f"wall per subtask ({top} views) {_f(get('ours', top, True, 'wall_s_per_subtask'))} s at 1 s/call")
    return f"{len(report.scenarios)} scenario(s) x {report.episodes} episode(s) in {report.elapsed_s:.0f} s: " + "; ".join(parts)
