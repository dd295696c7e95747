"""The grasp benchmark: every graspable library category x seeds, for each method, on the truth and the
grounded region; success, validation rate, contacts in the region, penetration and throughput.

Regions: "truth" is the library's grasp part (`grasp_objects.library_grasp_problem`); "grounded"
is the affordance stage of the Grounder on the object rendered alone on the table: three cameras,
each view's box of the grasp part drawn the way the simulated VLM draws it (the box of the part's
visible pixels, every edge moved by the default noise profile's Gaussian; no box where fewer than
`MIN_VISIBLE_PX` pixels of the part show), voted onto dense surface samples
(`grounding.vote_affordance_region`, depth visibility). The earlier grounding stages (plan,
keypoints, object match) are not run: the object is given. Results on it are labelled
"simulated VLM".

Methods: "template", "optimize", "optimize_no_aff" (the optimizer without L_aff) and "auto"
(template for a handle-like region, else the optimizer: `generate_grasps` decides, and its result
equals the chosen method's, so it is taken from that run rather than generated twice).
Every method's candidates come from `grasp.generate_grasps` with no validation; the best `top_k` are
then validated with the fixed protocol by a `grasp.parallel.ValidationPool` (2 worker processes).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from zerodex.bench.grasp_objects import GROUND_TRUTH_REGION_LABEL, LibraryGraspProblem, graspable_categories, library_grasp_problem
from zerodex.errors import ZeroDexError
from zerodex.grasp.errors import GraspError
from zerodex.grasp.template import IN_REGION_M

METHODS: tuple[str, ...] = ("template", "optimize", "optimize_no_aff", "auto")
REGIONS: tuple[str, ...] = ("truth", "grounded")
#: (generate_grasps method, use_affordance) of each benchmark method.
METHOD_ARGS: dict[str, tuple[str, bool]] = {"template": ("template", True), "optimize": ("optimize", True),
                                            "optimize_no_aff": ("optimize", False), "auto": ("auto", True)}
TOP_K = 8
#: Cameras, image size and the fewest visible part pixels for a box, of the grounded region's render.
GROUNDED_CAMERAS = 3
GROUNDED_SIZE_PX = (320, 240)
MIN_VISIBLE_PX = 30
VLM_LABEL = "simulated VLM (boxes of the visible grasp part with the default profile's edge noise)"
QUICK = {"categories": ("can", "mug"), "seeds": (0,), "methods": ("template", "auto"), "top_k": 2}
DEFAULT_SEEDS = (0,)


@dataclass
class ObjectOutcome:
    """One method on one object and region."""

    method: str
    region: str
    category: str
    seed: int
    method_used: str = ""
    candidates: int = 0
    generate_s: float = 0.0
    validated: int = 0
    passed: int = 0
    validate_s: float = 0.0
    contacts: int = 0
    contacts_in_region: int = 0
    penetrations_m: list[float] = field(default_factory=list)
    failures: dict[str, int] = field(default_factory=dict)
    """How the validated candidates that did not pass failed, by kind ("squeeze", "axis +fx",
    "touch", "penetration"), with counts."""
    error: str | None = None

    @property
    def success(self) -> bool:
        return self.passed > 0


@dataclass
class GraspBenchReport:
    outcomes: list[ObjectOutcome]
    notes: list[str]
    workers: int
    top_k: int
    wall_s: float
    true_mass: bool = False


def grounded_region(problem: LibraryGraspProblem, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The region voted from simulated-VLM boxes of the grasp part (see the module docstring): (N, 3)
    points and normals in the object frame. Raises the grounding's EmptyAffordanceRegionError."""
    from zerodex.grounding.affordance import AffordanceView, vote_affordance_region
    from zerodex.sim.cameras import default_rig
    from zerodex.sim.objects import build_object
    from zerodex.sim.sim_vlm.pointing import mask_box_px, noisy_box_yx_1000
    from zerodex.sim.sim_vlm.profile import load_profile
    from zerodex.sim.world import TABLE_TOP_Z_M, WORKSPACE_CENTER_WORLD, PlacedObject, build_world

    model = build_object(problem.category, problem.category, rng=np.random.default_rng(problem.seed))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7919]))
    yaw = rng.uniform(-np.pi, np.pi)
    pos = (WORKSPACE_CENTER_WORLD[0], WORKSPACE_CENTER_WORLD[1], TABLE_TOP_Z_M + model.rest_height_m + 0.002)
    quat = (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))
    w, h = GROUNDED_SIZE_PX
    world = build_world([PlacedObject(model, pos, quat)], default_rig(n_cameras=GROUNDED_CAMERAS, width=w, height=h),
                        include_robot=False)
    try:
        world.settle()
        T_world_obj = world.T_world_obj(model.name)
        # a piece's segmentation label is its primary part; the grasp part's pieces may have another
        # primary (a can's grasp band is its body), as the simulated VLM's surfaces do
        primaries = {model.pieces[i].part for i in model.piece_indices("grasp")}
        grasp_labels = np.array([i for i, (o, p) in enumerate(world.labels) if o == model.name and p in primaries])
        lut = np.concatenate([[0], world.geom_label]).astype(np.int32)
        profile = load_profile()
        views = []
        for cam in world.rig.cameras:
            v = world.renderer(cam.width, cam.height).render(world.data, cam.name, rgb=False, depth=True, segmentation=True)
            labels = lut[v.geom_ids + 1]
            mask = np.isin(labels, grasp_labels)
            box = None
            if mask.sum() >= MIN_VISIBLE_PX:
                box = noisy_box_yx_1000(mask_box_px(mask), cam, profile, rng)
            views.append(AffordanceView(cam, box, v.depth_m))
        mesh_world = model.mesh_obj().copy()
        mesh_world.apply_transform(T_world_obj)
        region = vote_affordance_region(mesh_world, views, visibility="depth", T_world_obj=T_world_obj, seed=seed)
    finally:
        world.close()
    return region.samples_obj, region.sample_normals_obj


def run_grasp_bench(categories: Sequence[str] | None = None, seeds: Sequence[int] = DEFAULT_SEEDS,
                    methods: Sequence[str] = METHODS, regions: Sequence[str] = REGIONS, top_k: int = TOP_K,
                    workers: int = 2, progress: Callable[[int, int, str], None] | None = None,
                    true_mass: bool = False) -> GraspBenchReport:
    """Run every method x region on every category x seed; `progress(done, total, what)` after each object.

    true_mass: the object's density set so that its mass is the library's true mass (the pipeline's
    estimate, from the volume at 500 kg/m^3, otherwise)."""
    from zerodex.grasp import GraspObject, GraspScene
    from zerodex.grasp.generate import generate_grasps
    from zerodex.grasp.parallel import ValidationPool

    cats = list(categories or graspable_categories())
    unknown = [m for m in methods if m not in METHODS] + [r for r in regions if r not in REGIONS]
    if unknown:
        raise ZeroDexError(f"bench grasp: unknown method or region {unknown}")
    t0 = time.perf_counter()
    outcomes: list[ObjectOutcome] = []
    notes: list[str] = []
    jobs = [(c, s, r) for c in cats for s in seeds for r in regions]
    pool = ValidationPool(workers=workers)
    try:
        for done, (category, seed, region) in enumerate(jobs):
            problem = library_grasp_problem(category, seed)
            if true_mass:
                density = problem.true_mass_kg / problem.object.volume_m3
                problem = dataclasses.replace(problem, object=GraspObject(problem.object.name, problem.object.pieces_obj, density))
            scene = GraspScene(problem.object)
            if region == "truth":
                p, n = problem.region_points_obj, problem.region_normals_obj
            else:
                try:
                    p, n = grounded_region(problem, seed)
                except ZeroDexError as exc:
                    notes.append(f"{category} seed {seed}: no grounded region ({exc})")
                    for m in methods:
                        outcomes.append(ObjectOutcome(m, region, category, seed, error=f"grounding: {exc}"))
                    if progress:
                        progress(done + 1, len(jobs), f"{category} seed {seed} {region}")
                    continue
            kd = _KDTree(p)
            runs: dict[tuple[str, bool], ObjectOutcome] = {}
            order = sorted(methods, key=lambda m: m == "auto")  # auto last (it runs generate_grasps(method="auto") itself)
            for m in order:
                gen_method, use_aff = METHOD_ARGS[m]
                out = ObjectOutcome(m, region, category, seed)
                try:
                    result = generate_grasps(scene, p, n, method=gen_method, num_validate=0, seed=seed, use_affordance=use_aff)
                except GraspError as exc:
                    out.error = str(exc)
                    outcomes.append(out)
                    runs[(gen_method, use_aff)] = out
                    continue
                grasps, batch = pool.validate_grasps(problem.object, result.grasps, top_k)
                out.method_used, out.candidates, out.generate_s = result.method_used, result.candidates, result.generate_s
                out.validate_s = batch.wall_s
                for g in grasps[:top_k]:
                    v = g.validation
                    out.validated += 1
                    out.passed += int(v.passed)
                    if not v.passed:
                        kind = failure_kind(v.reason)
                        out.failures[kind] = out.failures.get(kind, 0) + 1
                    out.penetrations_m.append(v.penetration_m)
                    if g.contacts:
                        d = kd.query(np.array([c.p_obj for c in g.contacts]))
                        out.contacts += len(d)
                        out.contacts_in_region += int(np.sum(d <= IN_REGION_M))
                outcomes.append(out)
                runs[(result.method_used if m == "auto" else gen_method, use_aff)] = out
            if progress:
                progress(done + 1, len(jobs), f"{category} seed {seed} {region}")
    finally:
        pool.close()
    errors = sorted({(o.method, o.error) for o in outcomes if o.error and not o.error.startswith("grounding")})
    for m, e in errors:
        notes.append(f"{m}: {e}")
    return GraspBenchReport(outcomes, notes, pool.workers, top_k, time.perf_counter() - t0, true_mass)


def report_rows(report: GraspBenchReport) -> list[dict]:
    """The issue's rows: per method x region x category, then per method x region with category "all"."""
    rows = []
    keys = sorted({(o.method, o.region) for o in report.outcomes}, key=lambda k: (METHODS.index(k[0]), REGIONS.index(k[1])))
    for method, region in keys:
        mine = [o for o in report.outcomes if o.method == method and o.region == region]
        cats = sorted({o.category for o in mine})
        for c in cats:
            rows.append(_row(method, region, c, [o for o in mine if o.category == c]))
        rows.append(_row(method, region, "all", mine))
    return rows


def report_to_json(report: GraspBenchReport, machine: dict) -> dict:
    """The issue's object; "mass" says which object masses the validation used; "unheld" lists every
    object (method x region x category x seed) without a holding grasp among its top k, with how
    its candidates failed."""
    mass = "library true mass" if report.true_mass else "estimated from the volume at 500 kg/m^3"
    unheld = [{"method": o.method, "region": o.region, "category": o.category, "seed": o.seed,
               "failures": dict(sorted(o.failures.items(), key=lambda kv: -kv[1])), "error": o.error}
              for o in report.outcomes if not o.success]
    return {"machine": machine, "vlm": VLM_LABEL, "mass": mass, "results": report_rows(report), "unheld": unheld}


def failure_kind(reason: str | None) -> str:
    """The kind of a validation failure: "axis +fx" from "axis +fx: moved 6.1 cm", "squeeze" from
    "squeeze: moved 7.3 cm, ...", "touch", "penetration"; "passed" for None."""
    if reason is None:
        return "passed"
    return reason.split(":", 1)[0].strip()


def _row(method: str, region: str, category: str, outs: list[ObjectOutcome]) -> dict:
    ok = [o for o in outs if o.error is None]
    validated = sum(o.validated for o in ok)
    passed = sum(o.passed for o in ok)
    contacts = sum(o.contacts for o in ok)
    gen_s = sum(o.generate_s for o in ok)
    val_s = sum(o.validate_s for o in ok)
    pens = [p for o in ok for p in o.penetrations_m]

    def ratio(a: float, b: float) -> float | None:
        return a / b if b > 0 else None

    return {
        "method": method,
        "region": region,
        "category": category,
        "objects": len(outs),
        "success_frac": ratio(sum(o.success for o in ok), len(outs)) if ok else None,
        "validated_frac": ratio(passed, validated),
        "contact_in_region_frac": ratio(sum(o.contacts_in_region for o in ok), contacts),
        "penetration_mm_mean": 1000.0 * float(np.mean(pens)) if pens else None,
        "candidates_per_s": ratio(sum(o.candidates for o in ok), gen_s),
        "validated_per_s": ratio(validated, val_s),
        "passes_per_s": ratio(passed, val_s),
        "wall_s_per_object": ratio(gen_s + val_s, len(ok)),
    }


class _KDTree:
    """Nearest region point distances (scipy's cKDTree)."""

    def __init__(self, points: np.ndarray) -> None:
        from scipy.spatial import cKDTree

        self._tree = cKDTree(np.asarray(points, dtype=np.float64))

    def query(self, q: np.ndarray) -> np.ndarray:
        return self._tree.query(np.atleast_2d(q))[0]


__all__ = ["GROUND_TRUTH_REGION_LABEL", "METHODS", "QUICK", "REGIONS", "VLM_LABEL", "GraspBenchReport", "ObjectOutcome",
           "grounded_region", "report_rows", "report_to_json", "run_grasp_bench"]
