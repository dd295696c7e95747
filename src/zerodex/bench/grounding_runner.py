"""The grounding benchmark (`zerodex bench grounding`): ours with 2, 3 and 5 views, with and without
refinement, against the single-view RGB-D baseline (stereo and exact depth), over the scenario suite.

Per episode (scenario, seed) the scene is drawn, settled and rendered once with the default
5-camera rig; fewer views use subsets of that render: 2 = front_left + left, 3 = front_left,
front_right, left (the default 3-camera rig), 5 = + right, back. (The default 2-camera rig is
the stereo pair, a 10 cm baseline: a depth sensor, not a multi-view rig.) Every method is
answered by one simulated VLM per episode (seed = episode seed); its answers are seeded per
query and view, so a view gets the same answer whichever subset it is part of, and the
comparison between view counts is paired. `ours` is the Grounder with free keypoints
(`mesh_aware=False`), `ours_mesh_aware` the default Grounder (mesh-aware keypoints) on the same
answers.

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

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from zerodex.bench.baseline_queries import baseline_samples
from zerodex.bench.grounding_scoring import AffordanceSample, Evaluation, Sample
from zerodex.bench.mesh_aware_study import LabelSample, default_config, floor_samples, study_result
from zerodex.bench.metrics import wall_at_latency
from zerodex.bench.noise_floor import triangulation_floor
from zerodex.bench.view_sets import FULL_RIG_CAMERAS, view_sets
from zerodex.bench.wait_clock import WaitClock
from zerodex.capture import Capture
from zerodex.errors import ZeroDexError
from zerodex.grounding.grounder import Grounder, GrounderConfig
from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.latency import LatencyBackend

DEFAULT_VIEWS = (2, 3, 5)
DEFAULT_EPISODES = 5
DEFAULT_LATENCY_S = 0.2
DEFAULT_TIMED_EPISODES = 1
AFFORDANCE_MODES = ("conditioned", "plan_only")
#: Client-side cap on calls in flight in the benchmark (the largest round, 5 views with plan-only
#: boxes and votes, stays below it, so rounds are never split by the cap).
BENCH_MAX_CONCURRENCY = 32
METHODS = ("rgbd_stereo", "rgbd_exact", "ours", "ours_mesh_aware")

ProgressFn = Callable[[int, int, str], None]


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
    #: per keypoint: free vs mesh-aware errors on the ours run's answers, and the floors
    label_samples: list[LabelSample] = field(default_factory=list)
    first_seed: int = 0
    affordance_modes: tuple[str, ...] = ()
    jobs: int = 1


def run_grounding_bench(
    scenarios: Sequence[str] | None = None,
    episodes: int = DEFAULT_EPISODES,
    views: Sequence[int] = DEFAULT_VIEWS,
    profile: str = "default",
    latency_s: float = DEFAULT_LATENCY_S,
    timed_episodes: int = DEFAULT_TIMED_EPISODES,
    first_seed: int = 0,
    progress: ProgressFn | None = None,
    compare_affordance: bool = False,
    jobs: int = 1,
) -> GroundingBenchReport:
    """Run every scenario for `episodes` seeds (first_seed, first_seed + 1, ...); see the module docstring.

    compare_affordance: also run the affordance variant that is not the default (a second Grounder
    run per view count, for the affordance table only); without it only the default variant runs.
    jobs: episodes run in this many worker processes at once (1: in this process). The figures do
    not depend on it; compute and wall times do, as the workers share the machine.
    """
    from zerodex.sim.scenarios import get_scenario, list_scenarios

    names = tuple(scenarios) if scenarios else tuple(list_scenarios())
    for name in names:
        get_scenario(name)  # unknown names fail here, listing the known ones
    if episodes < 1:
        raise ZeroDexError(f"bench grounding: --episodes must be at least 1, got {episodes}")
    if not latency_s > 0:
        raise ZeroDexError(f"bench grounding: --latency-s must be positive, got {latency_s}")
    if jobs < 1:
        raise ZeroDexError(f"bench grounding: --jobs must be at least 1, got {jobs}")
    vsets = view_sets(sorted({int(v) for v in views}))
    default_mode = GrounderConfig().affordance
    modes = tuple(AFFORDANCE_MODES) if compare_affordance else (default_mode,)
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
    from zerodex.sim.cameras import DEFAULT_HEIGHT, DEFAULT_WIDTH
    from zerodex.sim.sim_vlm.profile import load_profile

    report.sigma_px = load_profile(profile).point_sigma_px(DEFAULT_WIDTH, DEFAULT_HEIGHT)
    report.first_seed = first_seed
    report.affordance_modes = modes
    report.jobs = jobs
    t_start = time.perf_counter()
    episodes_todo = [(name, first_seed + k, k < timed_episodes) for name in names for k in range(episodes)]
    total = len(episodes_todo)
    kwargs = {"latency_s": latency_s, "default_mode": default_mode, "sigma_px": report.sigma_px, "modes": modes}
    outcomes: dict[tuple[str, int], tuple] = {}
    if jobs <= 1:
        for done, (name, seed, timed) in enumerate(episodes_todo):
            if progress is not None:
                progress(done, total, f"{name} seed {seed}")
            outcomes[(name, seed)] = run_episode(name, seed, vsets, profile, timed=timed, **kwargs)
    else:
        from concurrent.futures import as_completed

        from zerodex.processes import worker_pool

        with worker_pool(jobs) as pool:  # spawned: no renderer or event loop state inherited
            futures = {pool.submit(run_episode, name, seed, vsets, profile, timed=timed, **kwargs): (name, seed)
                       for name, seed, timed in episodes_todo}
            for done, fut in enumerate(as_completed(futures)):
                outcomes[futures[fut]] = fut.result()
                if progress is not None:
                    progress(done + 1, total, f"{futures[fut][0]} seed {futures[fut][1]}")
    for name, seed, _ in episodes_todo:  # the episodes' order, whatever order they finished in
        samples, aff, stereo_view, labelled = outcomes[(name, seed)]
        report.samples.extend(samples)
        report.label_samples.extend(labelled)
        report.affordance.extend(aff)
        report.stereo_view = stereo_view
    done = total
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
    sigma_px: float = 8.0,
    modes: Sequence[str] | None = None,
) -> tuple[list[Sample], list[AffordanceSample], str, list[LabelSample]]:
    """All methods on one scene; returns the samples, the affordance samples, the baseline's view
    and the per-keypoint mesh-aware study (ours_mesh_aware re-estimates the ours run's keypoints).
    modes: the affordance variants to run (default: the default one alone)."""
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
        ev = Evaluation.of(scene, gt, truth, known)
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
    labelled: list[LabelSample] = []
    rule = default_config(sigma_px)
    for n, names in vsets.items():
        sub = capture.subset(names)
        for mode in modes or (default_mode,):
            cfg = GrounderConfig(affordance=mode, refine=True, mesh_aware=False)  # type: ignore[arg-type]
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
                # ours_mesh_aware: the default pipeline (mesh-aware keypoints, then affordance and
                # refinement from them) on the same answers (the simulated VLM's answers are seeded
                # per query and view, and mesh-aware runs after every question is asked)
                mesh_cfg = replace(cfg, mesh_aware=True, mesh_aware_labels=rule.labels)
                t0 = time.perf_counter()
                mesh_result = Grounder(backend(None), mesh_cfg).ground_sync(sub, known)
                mesh_s = time.perf_counter() - t0
                labelled.extend(study_result(result, sub.rig, known, ev, n, seed, rule)[1])
                # same calls and rounds: the wall time differs by the computation only
                mesh_wall = None if wall_1s is None else wall_1s + max(0.0, mesh_s - compute)
                applied = sum(k.mesh_aware is not None and k.mesh_aware.applied for k in mesh_result.keypoints)
                for refine in (False, True):
                    samples.append(ev.ours_sample(result, n, refine, seed, compute, wall_1s))
                    mesh_sample = ev.ours_sample(mesh_result, n, refine, seed, mesh_s, mesh_wall, method="ours_mesh_aware")
                    mesh_sample.mesh_applied = applied
                    samples.append(mesh_sample)
        labelled.extend(floor_samples(sub.rig, known, ev, n, seed, sigma_px, rule))
    stereo_left = capture.rig.stereo_pairs[0].left
    samples.extend(baseline_samples(capture, ev, backend, stereo_left, seed, latency_s if timed else None))
    return samples, aff_samples, stereo_left, labelled

