"""The one entry point for grasps on an affordance region: template sampler, optimizer, or `auto`.

`generate_grasps(scene, region_points_obj, region_normals_obj, method)` is what the CLI, the
benchmark and the task pipeline call. `method`:

- "template": the cylindrical template sampler (`template.sample_template_grasps`);
- "optimize": the affordance-aware optimizer (`optimize.optimize_grasps`);
- "auto": the template sampler first, on any region (a handle-like one is wrapped about the fitted
  cylinder's axis, any other is approached along the region's normals); when fewer than
  `AUTO_ENOUGH` of its candidates meet the protocol's touch rule (the score's `gate` term), the
  optimizer runs too and the two lists are merged by score. `method_used` says "template" or
  "template+optimize". On a region lying low on the support (`pinch.is_low_region`: a hammer on
  its side, a flat wrapper) whose template candidates miss the touch rule, the pinch template
  (`pinch.sample_pinch_grasps`: from above, fingertips on the table top) runs before the
  optimizer is considered, and "+pinch" joins `method_used`.

Either way the candidates come back best first, the first `num_validate` carrying their six-axis
validation (`validation.validate_grasp`, the fixed protocol).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp
from zerodex.grasp.pinch import PinchSettings, is_low_region, sample_pinch_grasps
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.support import SupportPlane
from zerodex.grasp.template import CylinderFit, TemplateSettings, fit_cylinder, sample_template_grasps
from zerodex.grasp.validation import validate_grasp

METHODS: tuple[str, ...] = ("template", "optimize", "auto")
"""The names `generate_grasps` accepts."""
AUTO_ENOUGH = 4
"""`auto` runs the optimizer only when fewer template candidates than this meet the touch rule."""
APPROACH_BACKS_M: tuple[float, ...] = (0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10)
"""Palm back-offs (m, along the palm's z) at which the pregrasp hand must clear the object: the
motion layer's straight approach (`zerodex.motion.approach.APPROACH_DISTANCE_M`, 10 cm); the last
2 cm are left to the pose estimate's error and the fingers' own opening."""
MAX_APPROACH_PENETRATION_M = 0.001
"""How deep the pregrasp hand may dip into the object on the approach (the pregrasp's own rule)."""


@dataclass(frozen=True, eq=False)
class GenerationResult:
    """What `generate_grasps` made.

    grasps: every candidate, best first; the validated ones (the first `num_validate`) carry their
    validation. method_used: "template", "optimize", or what `auto` ran ("template", "template+pinch",
    "template+optimize", "template+pinch+optimize"). candidates: how many
    candidates were generated (closed and scored). generate_s / validate_s: wall time of generation
    (before validation) and of validation. fit: the region's cylinder fit (None when none was made).
    approach_rejected: candidates dropped because their open hand, backed off along every direction
    of `APPROACH_DIRECTIONS_PALM` (`APPROACH_BACKS_M`), sweeps through the object; they are not in
    `grasps` (the others carry the direction that clears it as `Grasp.approach_palm`).
    """

    grasps: tuple[Grasp, ...]
    method_used: str
    candidates: int
    generate_s: float
    validate_s: float
    fit: CylinderFit | None
    approach_rejected: int = 0

    @property
    def validated(self) -> tuple[Grasp, ...]:
        """The grasps that passed validation."""
        return tuple(g for g in self.grasps if g.validated)

    @property
    def candidates_per_s(self) -> float:
        return self.candidates / self.generate_s if self.generate_s > 0 else 0.0


def generate_grasps(scene: GraspScene, region_points_obj: np.ndarray, region_normals_obj: np.ndarray,
                    method: str = "auto", num_validate: int = 8, seed: int = 0,
                    use_affordance: bool = True, pose_filter: Callable[[np.ndarray], bool] | None = None,
                    template_settings: TemplateSettings | None = None,
                    support: SupportPlane | None = None,
                    approach_filter: ApproachFilter | None = None) -> GenerationResult:
    """Grasps of `scene`'s object on the region ((N, 3) points and outward normals, object frame).

    use_affordance: the optimizer's L_aff on (False: the ablation); the template sampler places
    the palm on the region by construction and ignores it. pose_filter: a palm pose `T_obj_palm`
    it answers False for is dropped (before closing the fingers in the template; from the
    optimizer's output). template_settings: the template's grid (its max_validations and seed are
    set from `num_validate` and `seed`). support: the surface under the object (the table); both
    generators drop candidates whose open or closed hand comes closer to it than its clearance.
    approach_filter: what else the straight approach must clear (the other objects of a scene,
    which this scene does not hold): `approach_clear` prefers a direction it accepts.
    """
    if method not in METHODS:
        raise GraspError(f"grasp generation: method must be one of {', '.join(METHODS)}, got {method!r}")
    if num_validate < 0:
        raise GraspError(f"grasp generation: num_validate must be at least 0, got {num_validate}")
    p, n = _region(region_points_obj, region_normals_obj)
    fit = fit_cylinder(p, n)
    if method == "template":
        base = template_settings or TemplateSettings()
        r = sample_template_grasps(scene, p, n, replace(base, max_validations=num_validate, seed=seed), pose_filter,
                                   support)
        t0 = time.perf_counter()
        kept, dropped = approach_clear(scene, r.grasps, support=support, approach_filter=approach_filter)
        return GenerationResult(kept, "template", len(r.grasps), r.generate_s + time.perf_counter() - t0,
                                r.validate_s, r.fit, dropped)
    if method == "optimize":
        o = _optimize(scene, p, n, num_validate, seed, use_affordance, pose_filter, support)
        t0 = time.perf_counter()
        kept, dropped = approach_clear(scene, o.grasps, support=support, approach_filter=approach_filter)
        return GenerationResult(kept, "optimize", o.candidates, o.generate_s + time.perf_counter() - t0,
                                o.validate_s, fit, dropped)
    # auto: the template; the optimizer too when too few template candidates touch as the protocol asks
    # (counted after the approach check: a candidate whose approach sweeps through the object is none)
    base = template_settings or TemplateSettings()
    r = sample_template_grasps(scene, p, n, replace(base, max_validations=0, seed=seed), pose_filter, support)
    t0 = time.perf_counter()
    grasps, dropped = approach_clear(scene, r.grasps, support=support, approach_filter=approach_filter)
    used, count, generate_s = "template", len(r.grasps), r.generate_s + time.perf_counter() - t0
    if sum(g.energies.get("gate", 0.0) > 0 for g in grasps) < AUTO_ENOUGH and is_low_region(p, support):
        pr = sample_pinch_grasps(scene, p, support, PinchSettings(seed=seed), pose_filter)
        t0 = time.perf_counter()
        kept, more = approach_clear(scene, pr.grasps, support=support, approach_filter=approach_filter)
        grasps = tuple(sorted(grasps + kept, key=lambda g: -g.score))
        used, count, dropped = used + "+pinch", count + len(pr.grasps), dropped + more
        generate_s += pr.generate_s + time.perf_counter() - t0
    if sum(g.energies.get("gate", 0.0) > 0 for g in grasps) < AUTO_ENOUGH:
        o = _optimize(scene, p, n, 0, seed, use_affordance, pose_filter, support)
        t0 = time.perf_counter()
        kept, more = approach_clear(scene, o.grasps, support=support, approach_filter=approach_filter)
        grasps = tuple(sorted(grasps + kept, key=lambda g: -g.score))
        used, count, dropped = used + "+optimize", count + o.candidates, dropped + more
        generate_s += o.generate_s + time.perf_counter() - t0
    t0 = time.perf_counter()
    protocol = base.protocol
    grasps = tuple(g.with_validation(validate_grasp(scene, g.T_obj_palm, g.q_grasp_rad, g.q_squeeze_rad, protocol))
                   if i < num_validate else g for i, g in enumerate(grasps))
    return GenerationResult(grasps, used, count, generate_s, time.perf_counter() - t0, r.fit, dropped)


def approach_clear(scene: GraspScene, grasps: tuple[Grasp, ...], backs_m: tuple[float, ...] = APPROACH_BACKS_M,
                   support: SupportPlane | None = None,
                   directions_palm: tuple[tuple[float, float, float], ...] | None = None,
                   approach_filter: ApproachFilter | None = None,
                   ) -> tuple[tuple[Grasp, ...], int]:
    """The grasps (order kept) whose pregrasp hand clears the object all along a straight approach
    (`GraspScene.approach_penetration_m` at `backs_m`), each carrying the first direction of
    `directions_palm` (default `APPROACH_DIRECTIONS_PALM`: the palm's z, then tilted towards the
    fingertips, the wrist and the sides) along which it does, and how many were dropped. With
    `support`, a direction must also keep the hand above the support's clearance; when none does,
    the palm's z is kept if it clears the object (the motion layer then judges the table). An opposed
    thumb that passes through a mug on the way to its far side pushes the mug over before the fingers
    close; the same grasp reached with the fingertips drawn back clears it.

    `approach_filter(T_obj_palm, q_pregrasp_rad, direction_palm)`: False for a direction whose
    approach meets something outside this scene (a basket beside the object); the first direction
    that clears the object, the support and it is taken, else the first that clears the object
    and the support (the motion layer judges the rest: the filter only chooses, it drops nothing)."""
    dirs = APPROACH_DIRECTIONS_PALM if directions_palm is None else tuple(tuple(map(float, d)) for d in directions_palm)
    kept = []
    for g in grasps:
        clears: dict[tuple[float, float, float], bool] = {}  # the scene's check costs ~10 ms: each direction once

        def clear(d: tuple[float, float, float]) -> bool:
            if d not in clears:
                clears[d] = scene.approach_penetration_m(g.T_obj_palm, g.q_pregrasp_rad, backs_m, np.asarray(d),
                                                         support) <= MAX_APPROACH_PENETRATION_M
            return clears[d]

        chosen = None
        if approach_filter is not None:  # the filter is cheaper than the scene's check: it goes first
            chosen = next((d for d in dirs if approach_filter(g.T_obj_palm, g.q_pregrasp_rad, np.asarray(d))
                           and clear(d)), None)
        if chosen is None:
            chosen = next((d for d in dirs if clear(d)), None)
        if chosen is None and support is not None and \
                scene.approach_penetration_m(g.T_obj_palm, g.q_pregrasp_rad, backs_m) <= MAX_APPROACH_PENETRATION_M:
            chosen = (0.0, 0.0, 1.0)
        if chosen is not None:
            kept.append(g if np.allclose(chosen, g.approach_palm) else g.with_approach(np.asarray(chosen)))
    return tuple(kept), len(grasps) - len(kept)


ApproachFilter = Callable[[np.ndarray, np.ndarray, np.ndarray], bool]
"""(T_obj_palm (4, 4), q_pregrasp_rad (6,), direction_palm (3,)) -> whether that straight approach
is clear of what the grasp scene does not hold (`approach_clear`)."""


def _tilted(degrees: float) -> tuple[tuple[float, float, float], ...]:
    """The palm's z tilted by `degrees` towards +x (the fingertips: the hand comes in drawn back
    towards the wrist), -x, +y and -y, in that order."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return ((s, 0.0, c), (-s, 0.0, c), (0.0, s, c), (0.0, -s, c))


APPROACH_DIRECTIONS_PALM: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 1.0), *_tilted(30.0), *_tilted(60.0))
"""The approach directions `approach_clear` tries, in order (palm frame, unit): straight along the
palm's z first, then 30 and 60 degrees off it. Measured on the grasp library (seed 0, truth region,
template candidates): of the candidates the straight approach drops on mug, pot, bowl, pan and book,
all but one clear at 30 degrees towards the fingertips."""


def _optimize(scene: GraspScene, p: np.ndarray, n: np.ndarray, num_validate: int, seed: int, use_affordance: bool,
              pose_filter: Callable[[np.ndarray], bool] | None, support: SupportPlane | None = None):
    from zerodex.grasp.optimize import OptimizeSettings, optimize_grasps

    return optimize_grasps(scene, p, n, OptimizeSettings(seed=seed, use_affordance=use_affordance,
                                                         max_validations=num_validate), pose_filter, support)


def _region(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.all(np.isfinite(p)):
        raise GraspError(f"grasp generation: region points must be a finite, non-empty (N, 3) array, got shape {p.shape}")
    if n.shape != p.shape or not np.all(np.isfinite(n)):
        raise GraspError(f"grasp generation: region normals must be finite and match the points {p.shape}, got {n.shape}")
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    if np.any(norm < 1e-9):
        raise GraspError("grasp generation: a region normal has zero length")
    return p, n / norm
