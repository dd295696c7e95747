"""The Grounder: stages 1 to 6 of the pipeline, from a capture and an instruction to 3D keypoints.

Queries are scheduled by dependency, not by stage number:

    round 1  roles and plan (every view)
    round 2  reference-view points + per-view points of every other view (+ plan-only affordance
             boxes), all concurrently: they depend only on the plan
    lift     robust triangulation per keypoint; accepted when support >= tau * M
    round 3  ray votes for keypoints whose triangulation was not accepted (+ affordance boxes
             conditioned on the projected lifted grasp point), all concurrently
    round 4  only for keypoints whose voting found no winner: the fallback vote round (the
             regular voters re-asked with renumbered markers, and the views not asked before,
             such as the reference's stereo partner)
    then     mesh-aware keypoints (GrounderConfig.mesh_aware, on by default: grasp, tip and
             placement points re-estimated on the known objects' meshes, `mesh_aware_keypoint`),
             affordance region on the manipulated object's mesh, collision-aware refinement

No single point of failure: a keypoint whose triangulation was not accepted and whose ray voting
found no winner takes the first of these that yields a point (FALLBACKS), flagged with its name
and a lower confidence (CONFIDENCE), and fails only when none does, with failure_reason
"lift_failed" and the trail of what was tried:
    1. revote_renumbered        the regular voters again, markers renumbered (tally)
    2. triangulation_below_tau  the lift, supported by >= 2 views spanning the angle, below tau * M
    3. reference_depth          the reference view's depth image at the reference answer
    4. stereo_partner_vote      the tally with the views first asked in the fallback round
    5. narrow_triangulation     the lift whatever its angle
A flagged point is used downstream like any other (the affordance stage matches the object on it).

Each stage is a method or function with small typed inputs and outputs, so that a caller (the
closed loop) can re-run one of them: `Grounder.plan` -> PlanStage, `Grounder.localize` ->
Localization, `lift_keypoint` -> LiftedKeypoint, `vote_request` -> VoteRequest (the ray-vote
queries of one keypoint), `resolve_keypoint` -> KeypointOutcome, `Grounder.manipulated_object`,
`Grounder.affordance_region`, `Grounder.refine`. `Grounder.ground_keypoint` re-grounds ONE
semantic point (localize, lift, vote, mesh-aware) without re-asking the plan.

The Grounder depends only on the capture (rig, images, optional depth), the known objects
(meshes and poses) and a `VLMBackend`; it never reads simulator ground truth.
"""

from __future__ import annotations

import asyncio
import time
import zlib
from dataclasses import dataclass, field, replace
from typing import Any, Literal, Mapping, Sequence

import numpy as np
import trimesh

from zerodex.capture import Capture
from zerodex.geometry.rays import RayCandidates, ray_candidates
from zerodex.geometry.rig import Rig
from zerodex.geometry.robust_lift import LiftResult, accepted, robust_lift
from zerodex.geometry.winding import points_inside_mesh
from zerodex.grounding.affordance import AffordanceRegion, AffordanceView, vote_affordance_region
from zerodex.grounding.baseline_rgbd import lift_pixel_with_depth
from zerodex.grounding.errors import (
    DepthLiftError,
    GroundingError,
    LiftError,
    NoCollisionFreePlacementError,
    NoVotesError,
    ObjectMatchError,
    PlanError,
)
from zerodex.grounding.markers import MarkedView, draw_ray_candidates, renumbering
from zerodex.grounding.mesh_aware import DEFAULT_LABELS as MESH_AWARE_LABELS
from zerodex.grounding.mesh_aware import MeshAwareConfig, MeshAwarePoint, apply_to_keypoint
from zerodex.grounding.refinement import Obstacle, PlacedShape, Refinement, SceneGeometry, refine_placement
from zerodex.grounding.voting import Ballot, VoteResult, tally_votes
from zerodex.known_objects import KnownObject
from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.errors import VLMError
from zerodex.vlm.queries import (
    GraspAffordanceAnswer,
    GraspAffordanceQuery,
    Marker,
    PointTarget,
    PointsAnswer,
    QueryImage,
    RayVoteAnswer,
    RayVoteQuery,
    ReferencePointsQuery,
    RoleObject,
    RolesPlanAnswer,
    RolesPlanQuery,
    ViewPointsQuery,
    point_targets_from_plan,
)

AffordanceMode = Literal["conditioned", "plan_only", "off"]
#: Object categories treated as the static support surface when no category says "table".
TABLE_CATEGORIES = ("table",)
#: The fallbacks a keypoint goes through, in this order, when its triangulation was not accepted
#: and ray voting found no winner (module docstring, docs/grounding.md "Fallbacks").
FALLBACKS = ("revote_renumbered", "triangulation_below_tau", "reference_depth", "stereo_partner_vote", "narrow_triangulation")
#: Confidence of a keypoint by the evidence that gave its point: the regular path ("triangulation",
#: "ray_voting") or a fallback. Levels, not probabilities: they order the evidence.
CONFIDENCE: dict[str, float] = {
    "triangulation": 1.0,
    "ray_voting": 0.8,
    "revote_renumbered": 0.6,
    "triangulation_below_tau": 0.5,
    "reference_depth": 0.4,
    "stereo_partner_vote": 0.3,
    "narrow_triangulation": 0.1,
}
#: A view not asked in the regular vote round (too few markers) votes in the fallback round when
#: at least this many candidates can be drawn there.
MIN_PARTNER_MARKERS = 2


@dataclass(frozen=True)
class GrounderConfig:
    """Parameters of grounding (defaults: the paper's values).

    tau_frac: triangulation is accepted when its support reaches tau_frac * M views, and
    min_triangulation_angle_deg: when the supporting views' rays also span at least this angle at
    the point (the paper has no such test; without it two views of a narrow stereo pair can agree
    on a point whose depth is off by decimetres, and the lift is wrongly accepted; 20 degrees, not
    10: on the tuning seeds 100-119 every lift accepted at 10 to 25 degrees was 27 to 31 cm off,
    while a wide pair, 85 to 90 degrees, agreed to 2 to 3 cm).
    epsilon_px: reprojection threshold at 640x480, scaled with each image's diagonal.
    min_depth_m, max_depth_m, depth_step_m: ray-voting candidates along the reference ray (camera z).
    top_m: candidates each view may vote for. min_vote_markers: a view where fewer candidates
    can be drawn (the reference ray seen nearly end-on, as from the reference's stereo partner,
    bunches them up) is not asked to vote: its choice says little about depth. affordance: "conditioned" (boxes asked after the lift,
    with the projected grasp point as a hint), "plan_only" (boxes asked with the points, from the
    plan alone) or "off". affordance_tau: multi-view inclusion threshold. refine: run
    collision-aware refinement of placement points; refine_terminal: also of tool terminal
    points (off by default: the tool's orientation at the terminal point is the atomic action's
    choice, and checking the tool in its resting orientation there, as the benchmark measured,
    raised L_apply by 0.4 to 0.9 cm on sweeping and found no free spot at all for pouring). object_match_radius_m: the known
    object nearest the lifted grasp point is the manipulated one if its surface is this close.
    """

    tau_frac: float = 0.5
    min_triangulation_angle_deg: float = 20.0
    epsilon_px: float = 20.0
    min_depth_m: float = 0.5
    max_depth_m: float = 2.0
    depth_step_m: float = 0.05
    top_m: int = 3
    min_vote_markers: int = 5
    affordance: AffordanceMode = "plan_only"
    affordance_tau: float = 0.65
    refine: bool = True
    refine_terminal: bool = False
    refine_tolerance_m: float = 0.001
    object_match_radius_m: float = 0.05
    #: Re-estimate keypoints of these labels on the known objects' meshes and poses after the
    #: lift / vote, keeping the free point (grounding/mesh_aware.py; on by default: paired on the
    #: benchmark's tuning seeds it lowers the mean keypoint error, docs/grounding.md).
    mesh_aware: bool = True
    mesh_aware_labels: tuple[str, ...] = MESH_AWARE_LABELS

    def __post_init__(self) -> None:
        if not 0.0 < self.tau_frac <= 1.0:
            raise GroundingError(f"tau_frac must be in (0, 1], got {self.tau_frac}")
        if not self.epsilon_px > 0:
            raise GroundingError(f"epsilon_px must be positive, got {self.epsilon_px}")
        if not 0.0 < self.min_depth_m < self.max_depth_m or not self.depth_step_m > 0:
            raise GroundingError(
                f"ray depths need 0 < min < max and step > 0, got {self.min_depth_m}, {self.max_depth_m}, {self.depth_step_m}"
            )
        if self.top_m < 1:
            raise GroundingError(f"top_m must be at least 1, got {self.top_m}")
        if self.affordance not in ("conditioned", "plan_only", "off"):
            raise GroundingError(f"affordance must be 'conditioned', 'plan_only' or 'off', got {self.affordance!r}")


@dataclass(frozen=True, eq=False)
class KeypointResult:
    """One semantic point, lifted to the world frame, with the evidence that produced it.

    method: "triangulation" (support reached tau), "ray_voting" (the fallback), "depth" (the
        reference view's depth image, a last resort) or "failed".
    answers_yx_1000: view -> the VLM's [y, x] in 0..1000 on that view, or None (null answer / error).
    lift: the robust lift over all answers; votes: the tally that gave the point, when one did.
    ballots: the ray-vote round's ballots; fallback_ballots: those of the fallback round (re-asked
        views with renumbered markers, `renumbered_views`, and views first asked then, `partner_views`).
    fallback: None when the regular path (accepted triangulation, or ray voting with a winner)
        gave the point, else which fallback did (FALLBACKS, in the order they are tried);
        fallback_trail: each step tried after the regular path, in order, and what it found.
    confidence: by the evidence that gave the point (CONFIDENCE; 0 when failed).
    failure / failure_reason: why no point was found, in words and as a stable code.
    """

    target: PointTarget
    point_world: np.ndarray | None
    method: str
    answers_yx_1000: dict[str, tuple[float, float] | None]
    lift: LiftResult
    accepted_triangulation: bool
    votes: VoteResult | None = None
    candidates: RayCandidates | None = None
    ballots: tuple[Ballot, ...] = ()
    fallback: str | None = None
    confidence: float = 0.0
    fallback_trail: tuple[str, ...] = ()
    fallback_ballots: tuple[Ballot, ...] = ()
    renumbered_views: tuple[str, ...] = ()
    partner_views: tuple[str, ...] = ()
    failure_reason: str | None = None
    failure: str | None = None
    #: with GrounderConfig.mesh_aware: the free point (lift or vote) and the mesh-aware outcome
    free_point_world: np.ndarray | None = None
    mesh_aware: MeshAwarePoint | None = None

    @property
    def flagged(self) -> bool:
        """The point came from a fallback: usable, with a lower confidence."""
        return self.fallback is not None and self.point_world is not None


@dataclass(frozen=True, eq=False)
class RefinementResult:
    """Refinement of one placement or terminal point: what moved, or why nothing was found."""

    keypoint: str
    kind: str
    refinement: Refinement | None
    failure: str | None = None


@dataclass(frozen=True, eq=False)
class AffordanceResult:
    mode: AffordanceMode
    boxes_yx_1000: dict[str, tuple[float, float, float, float] | None]
    region: AffordanceRegion | None
    object_name: str | None
    failure: str | None = None


@dataclass(frozen=True, eq=False)
class GroundingResult:
    """Everything the Grounder found for one capture and instruction."""

    instruction: str
    views: tuple[str, ...]
    plan: RolesPlanAnswer
    mode: str
    reference_view: str
    keypoints: tuple[KeypointResult, ...]
    manipulated_object: str | None
    affordance: AffordanceResult | None
    refinements: tuple[RefinementResult, ...]
    rounds: tuple[dict[str, Any], ...]
    marked_views: dict[str, dict[str, MarkedView]] = field(default_factory=dict)
    failures: tuple[str, ...] = ()

    def keypoint(self, label: str) -> KeypointResult | None:
        """The first keypoint with this label (GRASP, FUNCTIONAL_TIP, APPLY_ACTION, WAYPOINT)."""
        return next((k for k in self.keypoints if k.target.label == label), None)

    def refined_point(self, name: str) -> np.ndarray | None:
        """The refined position of keypoint `name` if refinement moved or confirmed it, else its lifted point."""
        for r in self.refinements:
            if r.keypoint == name and r.refinement is not None:
                return r.refinement.point_world
        kp = next((k for k in self.keypoints if k.target.name == name), None)
        return None if kp is None else kp.point_world

    @property
    def vlm_calls(self) -> int:
        return int(sum(r["calls"] for r in self.rounds))


# ------------------------------------------------------------------ values passed between stages
@dataclass(frozen=True, eq=False)
class PlanStage:
    """Round 1's outcome: the plan, its reference view, the points to localize and the object to
    manipulate. `plan` and `manipulated` are None only when one keypoint is re-grounded alone."""

    text: str
    plan: RolesPlanAnswer | None
    reference_view: str
    targets: tuple[PointTarget, ...]
    manipulated: RoleObject | None
    grasp_target: PointTarget | None

    @property
    def part_description(self) -> str:
        return self.grasp_target.description if self.grasp_target else "the part the hand should hold"


@dataclass(frozen=True, eq=False)
class Localization:
    """Round 2's outcome: each view's PointsAnswer (None: the query failed), the plan-only box
    answers in rig order (empty unless asked), and what failed, in words."""

    reference_view: str
    per_view: Mapping[str, PointsAnswer | None]
    plan_only_boxes: tuple[Any, ...] = ()
    failures: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class LiftedKeypoint:
    """One target's per-view answers ([y, x] in 0..1000 or None) and their robust lift."""

    target: PointTarget
    answers_yx_1000: dict[str, tuple[float, float] | None]
    lift: LiftResult
    accepted: bool


@dataclass(frozen=True, eq=False)
class VoteRequest:
    """Ray voting for one keypoint: the candidates, the marked views and one query per marked view
    (same order as `marked`)."""

    target: PointTarget
    candidates: RayCandidates
    marked: dict[str, MarkedView]
    queries: tuple[RayVoteQuery, ...]


@dataclass(frozen=True, eq=False)
class FallbackRequest:
    """The fallback vote round of one keypoint: the declining views re-asked with renumbered
    markers (`renumbered`), the views not asked before (`partners`: too few markers for the
    regular round, as the reference's stereo partner), and one query per entry (renumbered first)."""

    target: PointTarget
    renumbered: dict[str, MarkedView]
    partners: dict[str, MarkedView]
    queries: tuple[RayVoteQuery, ...]


@dataclass(frozen=True, eq=False)
class KeypointOutcome:
    """A keypoint's result and the failure lines it adds to the grounding."""

    keypoint: KeypointResult
    failures: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class KeypointGrounding:
    """`Grounder.ground_keypoint`'s result: the keypoint, the rounds it took, its marked views."""

    keypoint: KeypointResult
    rounds: tuple[dict[str, Any], ...]
    marked_views: dict[str, MarkedView]
    failures: tuple[str, ...] = ()


class Grounder:
    """Runs stages 1-6 on a capture through `backend` (see the module docstring)."""

    def __init__(self, backend: VLMBackend, config: GrounderConfig | None = None) -> None:
        if not isinstance(backend, VLMBackend):
            raise GroundingError(f"backend must be a VLMBackend, got {type(backend).__name__}")
        self.backend = backend
        self.config = config or GrounderConfig()

    def ground_sync(self, capture: Capture, known_objects: Sequence[KnownObject] = (), instruction: str | None = None) -> GroundingResult:
        """`ground` for synchronous callers (runs its own event loop)."""
        return asyncio.run(self.ground(capture, known_objects, instruction))

    async def ground(self, capture: Capture, known_objects: Sequence[KnownObject] = (), instruction: str | None = None) -> GroundingResult:
        """Stages 1 to 6 on `capture` (see the module docstring for the rounds)."""
        cfg = self.config
        text = instruction_text(capture, instruction)
        images = query_images(capture)
        rounds: list[dict[str, Any]] = []
        failures: list[str] = []

        plan = await self.plan(capture, text, images, rounds)
        loc = await self.localize(capture, text, plan, plan.targets, images, rounds, with_boxes=cfg.affordance == "plan_only")
        failures += loc.failures
        lifted = {t.name: lift_keypoint(capture.rig, t, loc.per_view, cfg) for t in plan.targets}

        # ---- round 3: ray votes for unaccepted keypoints (+ conditioned affordance boxes)
        t0 = time.perf_counter()
        requests = {
            name: req for name, lk in lifted.items() if not lk.accepted
            for req in [vote_request(capture, text, plan.reference_view, lk, cfg)] if req is not None
        }
        # Conditioned boxes need the lifted grasp point: when triangulation gave it, they go out
        # together with the votes; when the grasp point itself needs voting, in a round after.
        grasp_lift_point = None
        if plan.grasp_target is not None and lifted[plan.grasp_target.name].accepted:
            grasp_lift_point = lifted[plan.grasp_target.name].lift.point_world
        conditioned_early = cfg.affordance == "conditioned" and grasp_lift_point is not None
        cond_queries = conditioned_box_queries(text, capture.rig, images, grasp_lift_point, plan) if conditioned_early else []
        vote_queries = [q for req in requests.values() for q in req.queries]
        batch = vote_queries + cond_queries
        answers_batch = await self.backend.ask_many(batch, return_errors=True) if batch else []
        vote_answers, conditioned_answers = answers_batch[: len(vote_queries)], answers_batch[len(vote_queries) :]
        if batch:
            kinds = (["ray_vote"] if vote_queries else []) + (["grasp_affordance"] if cond_queries else [])
            rounds.append({"round": 3, "queries": kinds, "calls": len(batch), "wall_s": time.perf_counter() - t0})
        answers_of: dict[str, list[Any]] = {}
        start = 0
        for name, req in requests.items():
            answers_of[name] = list(vote_answers[start : start + len(req.queries)])
            start += len(req.queries)

        outcomes = {t.name: resolve_keypoint(lifted[t.name], requests.get(t.name), answers_of.get(t.name, []), cfg) for t in plan.targets}
        # ---- keypoints still without a point: the fallbacks (one more vote round, then the rest)
        outcomes, fallback_marked = await self.fall_back(capture, text, plan.reference_view, outcomes, requests, rounds)
        keypoints: list[KeypointResult] = []
        for target in plan.targets:
            outcome = outcomes[target.name]
            keypoints.append(outcome.keypoint)
            failures += outcome.failures
        keypoints = [mesh_aware_keypoint(k, capture.rig, known_objects, cfg) for k in keypoints]

        grasp_kp = next((k for k in keypoints if k.target.label == "GRASP"), None)
        if grasp_lift_point is None and grasp_kp is not None:
            grasp_lift_point = grasp_kp.point_world
        if cfg.affordance == "conditioned" and not conditioned_early and grasp_lift_point is not None:
            t0 = time.perf_counter()
            cond_queries = conditioned_box_queries(text, capture.rig, images, grasp_lift_point, plan)
            conditioned_answers = await self.backend.ask_many(cond_queries, return_errors=True)
            rounds.append({"round": len(rounds) + 1, "queries": ["grasp_affordance"], "calls": len(cond_queries), "wall_s": time.perf_counter() - t0})

        # ---- the manipulated object, the affordance region
        known = list(known_objects)
        manip_obj = self.manipulated_object(known, grasp_lift_point, failures)
        affordance = None
        if cfg.affordance != "off":
            box_answers = loc.plan_only_boxes if cfg.affordance == "plan_only" else conditioned_answers
            affordance = self.affordance_region(capture, box_answers, manip_obj, known, failures)

        # ---- collision-aware refinement of placement and terminal points
        refinements: list[RefinementResult] = []
        if cfg.refine:
            refinements = self.refine(plan.plan, keypoints, manip_obj, known, failures)

        return GroundingResult(
            instruction=text,
            views=capture.rig.names,
            plan=plan.plan,
            mode="tool" if plan.plan.need_tool else "pick",
            reference_view=plan.reference_view,
            keypoints=tuple(keypoints),
            manipulated_object=None if manip_obj is None else manip_obj.name,
            affordance=affordance,
            refinements=tuple(refinements),
            rounds=tuple(rounds),
            marked_views={name: {**req.marked, **fallback_marked.get(name, {})} for name, req in requests.items()},
            failures=tuple(failures),
        )

    async def ground_keypoint(
        self,
        capture: Capture,
        target: PointTarget,
        reference_view: str,
        instruction: str | None = None,
        localization: Localization | None = None,
        known_objects: Sequence[KnownObject] = (),
    ) -> KeypointGrounding:
        """Ground ONE semantic point again (the closed loop's re-grounding of a keypoint).

        Asks the reference and per-view points for `target` alone (unless `localization` holds
        them already), lifts them, runs ray voting when the lift is not accepted and the
        fallbacks when voting finds no winner. The rounds are numbered from 1 within this call.
        With `GrounderConfig.mesh_aware`, the point is then re-estimated on `known_objects` as
        `ground` does (`mesh_aware_keypoint`).
        """
        cfg = self.config
        text = instruction_text(capture, instruction)
        if reference_view not in capture.rig:
            raise GroundingError(f"reference view {reference_view!r} is not a camera of the rig ({', '.join(capture.rig.names)})")
        images = query_images(capture)
        rounds: list[dict[str, Any]] = []
        failures: list[str] = []
        if localization is None:
            stage = PlanStage(text=text, plan=None, reference_view=reference_view, targets=(target,), manipulated=None, grasp_target=None)
            localization = await self.localize(capture, text, stage, (target,), images, rounds, with_boxes=False)
        failures += localization.failures
        lk = lift_keypoint(capture.rig, target, localization.per_view, cfg)
        req = None if lk.accepted else vote_request(capture, text, reference_view, lk, cfg)
        answers: list[Any] = []
        if req is not None and req.queries:
            t0 = time.perf_counter()
            answers = await self.backend.ask_many(list(req.queries), return_errors=True)
            rounds.append({"round": len(rounds) + 1, "queries": ["ray_vote"], "calls": len(req.queries), "wall_s": time.perf_counter() - t0})
        outcomes = {target.name: resolve_keypoint(lk, req, answers, cfg)}
        outcomes, fallback_marked = await self.fall_back(capture, text, reference_view, outcomes, {} if req is None else {target.name: req}, rounds)
        outcome = outcomes[target.name]
        return KeypointGrounding(
            keypoint=mesh_aware_keypoint(outcome.keypoint, capture.rig, known_objects, cfg),
            rounds=tuple(rounds),
            marked_views={**({} if req is None else req.marked), **fallback_marked.get(target.name, {})},
            failures=tuple(failures + list(outcome.failures)),
        )

    async def fall_back(
        self,
        capture: Capture,
        text: str,
        reference_view: str,
        outcomes: Mapping[str, KeypointOutcome],
        requests: Mapping[str, VoteRequest],
        rounds: list[dict[str, Any]],
    ) -> tuple[dict[str, KeypointOutcome], dict[str, dict[str, MarkedView]]]:
        """The fallbacks for every keypoint still without a point: one vote round for all of them
        (`fallback_request`, marked `"fallback": True` in `rounds`), then `resolve_fallback` each.

        Returns the outcomes (others unchanged) and, per keypoint, the fallback round's marked
        views (renumbered ones under '<view>.renumbered')."""
        cfg = self.config
        pending = {name: o for name, o in outcomes.items() if o.keypoint.point_world is None}
        if not pending:
            return dict(outcomes), {}
        fb = {name: fallback_request(capture, text, reference_view, o.keypoint, requests.get(name), cfg) for name, o in pending.items()}
        queries = [q for r in fb.values() if r is not None for q in r.queries]
        answers: list[Any] = []
        if queries:
            t0 = time.perf_counter()
            answers = await self.backend.ask_many(queries, return_errors=True)
            rounds.append({"round": len(rounds) + 1, "queries": ["ray_vote"], "calls": len(queries), "wall_s": time.perf_counter() - t0,
                           "fallback": True})
        out = dict(outcomes)
        marked: dict[str, dict[str, MarkedView]] = {}
        start = 0
        for name, o in pending.items():
            r = fb[name]
            n = 0 if r is None else len(r.queries)
            res = resolve_fallback(capture, reference_view, o.keypoint, r, answers[start : start + n], cfg)
            start += n
            out[name] = KeypointOutcome(res.keypoint, o.failures + res.failures)
            if r is not None:
                marked[name] = {**{f"{v}.renumbered": mv for v, mv in r.renumbered.items()}, **r.partners}
        return out, marked

    # ------------------------------------------------------------------------ stages 1 to 3
    async def plan(self, capture: Capture, text: str, images: Mapping[str, QueryImage], rounds: list[dict[str, Any]]) -> PlanStage:
        """Round 1: roles, reference view and plan from every view; the points the plan asks for."""
        rig = capture.rig
        views = rig.names
        t0 = time.perf_counter()
        try:
            plan = await self.backend.ask(RolesPlanQuery(instruction=text, images=tuple(images[v] for v in views)))
        except VLMError as exc:
            raise PlanError(f"reference grounding (roles and plan) failed: {exc}") from exc
        rounds.append({"round": len(rounds) + 1, "queries": ["roles_plan"], "calls": 1, "wall_s": time.perf_counter() - t0})
        assert isinstance(plan, RolesPlanAnswer)
        ref_view = plan.best_view
        if ref_view not in rig:
            raise PlanError(f"reference view {ref_view!r} is not a camera of the rig ({', '.join(views)})")
        targets = point_targets_from_plan(plan)
        if not targets:
            raise PlanError("the plan has no GRASP, APPLY_ACTION or WAYPOINT step to localize")
        manip = plan.tool if plan.need_tool else plan.target
        if manip is None:
            raise PlanError("the plan names no object to manipulate (no tool in tool mode, no target in pick mode)")
        grasp_target = next((t for t in targets if t.label == "GRASP"), None)
        return PlanStage(text=text, plan=plan, reference_view=ref_view, targets=tuple(targets), manipulated=manip, grasp_target=grasp_target)

    async def localize(
        self,
        capture: Capture,
        text: str,
        plan: PlanStage,
        targets: Sequence[PointTarget],
        images: Mapping[str, QueryImage],
        rounds: list[dict[str, Any]],
        with_boxes: bool,
    ) -> Localization:
        """Round 2: `targets` on the reference view and on every other view (+ plan-only boxes).

        A failed reference query raises PlanError; a failed query of another view counts as a
        null answer there and is listed in `Localization.failures`.
        """
        ref_view = plan.reference_view
        others = [v for v in capture.rig.names if v != ref_view]
        t0 = time.perf_counter()
        queries: list[Any] = [ReferencePointsQuery(instruction=text, images=(images[ref_view],), targets=tuple(targets))]
        queries += [ViewPointsQuery(instruction=text, images=(images[v],), targets=tuple(targets), reference_view=ref_view) for v in others]
        if with_boxes:
            queries += [
                GraspAffordanceQuery(instruction=text, images=(images[v],), object_description=plan.manipulated.name, part_description=plan.part_description)
                for v in capture.rig.names
            ]
        answers = await self.backend.ask_many(queries, return_errors=True)
        rounds.append({"round": len(rounds) + 1, "queries": sorted({q.kind for q in queries}), "calls": len(queries), "wall_s": time.perf_counter() - t0})
        ref_answer = answers[0]
        if isinstance(ref_answer, VLMError):
            raise PlanError(f"reference view '{ref_view}': localization failed: {ref_answer}")
        per_view: dict[str, PointsAnswer | None] = {ref_view: ref_answer}
        failures: list[str] = []
        for v, ans in zip(others, answers[1 : 1 + len(others)]):
            if isinstance(ans, VLMError):
                failures.append(f"view '{v}': point localization failed ({type(ans).__name__}); treated as null")
                per_view[v] = None
            else:
                per_view[v] = ans
        return Localization(reference_view=ref_view, per_view=per_view, plan_only_boxes=tuple(answers[1 + len(others) :]), failures=tuple(failures))

    # ------------------------------------------------------------------------ stages 5 and 6
    def manipulated_object(self, known: Sequence[KnownObject], grasp_point_world: np.ndarray | None, failures: list[str]) -> KnownObject | None:
        """The movable known object the grasp point lies on (None, with a failure line, if none)."""
        if grasp_point_world is None or not known:
            return None
        try:
            return match_object(known, np.asarray(grasp_point_world), self.config.object_match_radius_m)
        except ObjectMatchError as exc:
            failures.append(str(exc))
            return None

    def affordance_region(
        self,
        capture: Capture,
        box_answers: Sequence[Any],
        manip_obj: KnownObject | None,
        known: Sequence[KnownObject],
        failures: list[str],
    ) -> AffordanceResult:
        """Stage 5: the boxes of every view (in rig order) voted onto the manipulated object's mesh."""
        mode = self.config.affordance
        views = capture.rig.names
        boxes: dict[str, tuple[float, float, float, float] | None] = {}
        for v, ans in zip(views, box_answers):
            if isinstance(ans, GraspAffordanceAnswer) and ans.box_2d is not None:
                y1, x1, y2, x2 = ans.box_2d
                boxes[v] = (y1, x1, y2, x2) if (y2 > y1 and x2 > x1) else None
            else:
                boxes[v] = None
        if manip_obj is None:
            reason = "no known object matched the grasp point, so there is no mesh to vote on"
            failures.append(f"affordance: {reason}")
            return AffordanceResult(mode, boxes, None, None, reason)
        aviews = [AffordanceView(capture.rig[v], boxes.get(v), capture.depth.get(v)) for v in views]
        occluders = [o.mesh_world() for o in known if o.name != manip_obj.name]
        try:
            region = vote_affordance_region(manip_obj.mesh_world(), aviews, occluders, tau=self.config.affordance_tau,
                                            T_world_obj=manip_obj.T_world_obj)
        except GroundingError as exc:
            failures.append(f"affordance: {exc}")
            return AffordanceResult(mode, boxes, None, manip_obj.name, f"{exc.reason}: {exc}")
        return AffordanceResult(mode, boxes, region, manip_obj.name)

    def refine(
        self,
        plan: RolesPlanAnswer,
        keypoints: Sequence[KeypointResult],
        manip_obj: KnownObject | None,
        known: Sequence[KnownObject],
        failures: list[str],
    ) -> list[RefinementResult]:
        """Stage 6: placement (and, with refine_terminal, tool terminal) points moved out of collision."""
        out: list[RefinementResult] = []
        labels = ("WAYPOINT", "APPLY_ACTION") if self.config.refine_terminal else ("WAYPOINT",)
        to_refine = [k for k in keypoints if k.target.label in labels and k.point_world is not None]
        if not to_refine:
            return out
        if manip_obj is None:
            for k in to_refine:
                out.append(RefinementResult(k.target.name, k.target.label.lower(), None, "no manipulated object mesh"))
            return out
        scene = scene_geometry(known, exclude=(manip_obj.name,))
        mesh_world = manip_obj.mesh_world()
        tip = next((k for k in keypoints if k.target.label == "FUNCTIONAL_TIP" and k.point_world is not None), None)
        for k in to_refine:
            if plan.need_tool and k.target.label == "APPLY_ACTION" and tip is not None:
                # Terminal point of a tool: the tool keeps its orientation, its functional tip goes to the point.
                shape_mesh = mesh_world.copy()
                shape_mesh.apply_translation(-np.asarray(tip.point_world))
                shape = PlacedShape.from_mesh(shape_mesh, anchor="origin")
                kind = "terminal"
            else:
                shape = PlacedShape.from_mesh(mesh_world, anchor="bottom_centre")
                kind = "placement"
            try:
                ref = refine_placement(shape, np.asarray(k.point_world), scene, tolerance_m=self.config.refine_tolerance_m)
                out.append(RefinementResult(k.target.name, kind, ref))
            except NoCollisionFreePlacementError as exc:
                failures.append(f"{k.target.name}: refinement: {exc}")
                out.append(RefinementResult(k.target.name, kind, None, str(exc)))
        return out


# ---------------------------------------------------------------------------- stage functions
def mesh_aware_keypoint(keypoint: KeypointResult, rig: Rig, known_objects: Sequence[KnownObject], cfg: GrounderConfig) -> KeypointResult:
    """The keypoint re-estimated on the known objects' meshes and poses where `cfg.mesh_aware` and
    its label rule ask for it (grounding/mesh_aware.py); the free point stays in `free_point_world`
    and the outcome, also a rejected one, in `mesh_aware`. Unchanged otherwise."""
    if not cfg.mesh_aware:
        return keypoint
    rule = MeshAwareConfig(labels=cfg.mesh_aware_labels, epsilon_px=cfg.epsilon_px)
    return apply_to_keypoint(keypoint, rig, list(known_objects), rule)


def instruction_text(capture: Capture, instruction: str | None) -> str:
    """The instruction to ground: the one given, else the capture's (GroundingError when neither has one)."""
    text = (instruction or capture.instruction or "").strip()
    if not text:
        raise GroundingError(f"{capture.source}: no instruction given and the capture has none")
    return text


def query_images(capture: Capture) -> dict[str, QueryImage]:
    """Every view's image as a QueryImage, by view name."""
    return {name: QueryImage(name, pixels=capture.images[name]) for name in capture.rig.names}


def lift_keypoint(rig: Rig, target: PointTarget, per_view: Mapping[str, PointsAnswer | None], cfg: GrounderConfig) -> LiftedKeypoint:
    """Stage 4, first half: the robust lift of one target's answers over every view of `rig`."""
    answers: dict[str, tuple[float, float] | None] = {}
    observations: dict[str, np.ndarray | None] = {}
    for v in rig.names:
        ans = per_view.get(v)
        yx = None if ans is None else ans.by_name().get(target.name)
        answers[v] = None if yx is None else (float(yx[0]), float(yx[1]))
        observations[v] = None if yx is None else rig[v].yx_1000_to_pixels(np.array(yx, dtype=float).reshape(1, 2))[0]
    lift = robust_lift(rig, observations, epsilon_px=cfg.epsilon_px, min_angle_deg=cfg.min_triangulation_angle_deg)
    return LiftedKeypoint(target, answers, lift, accepted(lift, cfg.tau_frac, cfg.min_triangulation_angle_deg))


def vote_request(capture: Capture, text: str, reference_view: str, lifted: LiftedKeypoint, cfg: GrounderConfig) -> VoteRequest | None:
    """Stage 4, ray voting: candidates along the reference ray and one vote query per view where
    at least `min_vote_markers` of them can be drawn; None when the rig has no other view."""
    rig = capture.rig
    others = [v for v in rig.names if v != reference_view]
    if not others:
        return None
    ref_yx = lifted.answers_yx_1000[reference_view]
    assert ref_yx is not None  # the reference answer has no nulls
    uv_ref = rig[reference_view].yx_1000_to_pixels(np.array(ref_yx, dtype=float).reshape(1, 2))[0]
    cands = ray_candidates(rig, reference_view, uv_ref, min_depth_m=cfg.min_depth_m, max_depth_m=cfg.max_depth_m, step_m=cfg.depth_step_m)
    marked: dict[str, MarkedView] = {}
    queries: list[RayVoteQuery] = []
    for v in others:
        mv = draw_ray_candidates(capture.images[v], cands, v)
        if len(mv.markers) < max(1, cfg.min_vote_markers):
            continue
        marked[v] = mv
        queries.append(ray_vote_query(text, rig, v, mv, lifted.target, reference_view, cfg.top_m))
    return VoteRequest(lifted.target, cands, marked, tuple(queries))


def ray_vote_query(text: str, rig: Rig, view: str, marked: MarkedView, target: PointTarget, reference_view: str, top_m: int) -> RayVoteQuery:
    """The vote query of one view showing `marked`'s numbered markers (by the numbers shown)."""
    markers = tuple(
        Marker(index=m.shown, yx_1000=[float(x) for x in np.clip(rig[view].pixels_to_yx_1000(np.array(m.uv_px, dtype=float).reshape(1, 2))[0], 0, 1000)])
        for m in marked.markers
    )
    return RayVoteQuery(
        instruction=text,
        images=(QueryImage(view, pixels=marked.image, overlay="markers"),),
        target=target,
        markers=markers,
        top_m=top_m,
        reference_view=reference_view,
    )


def resolve_keypoint(lifted: LiftedKeypoint, request: VoteRequest | None, vote_answers: Sequence[Any], cfg: GrounderConfig) -> KeypointOutcome:
    """Stage 4, second half: the keypoint from its lift and, when the lift was not accepted, the
    answers to its vote queries (in `request.queries` order)."""
    target, answers, lift = lifted.target, lifted.answers_yx_1000, lifted.lift
    if lifted.accepted:
        kp = KeypointResult(target, np.asarray(lift.point_world), "triangulation", answers, lift, True, confidence=CONFIDENCE["triangulation"])
        return KeypointOutcome(kp)
    if request is None:
        reason = f"triangulation not accepted (support {lift.support}/{lift.num_views}) and no other view to vote"
        kp = KeypointResult(target, None, "failed", answers, lift, False, failure=reason, failure_reason="no_other_view")
        return KeypointOutcome(kp, (f"{target.name}: {reason}",))
    failures: list[str] = []
    ballots = []
    for query, ans in zip(request.queries, vote_answers):
        v = query.view
        if isinstance(ans, VLMError):
            failures.append(f"{target.name}: view '{v}': ray vote failed ({type(ans).__name__})")
            continue
        assert isinstance(ans, RayVoteAnswer)
        ballots.append(Ballot(v, tuple(ans.candidates), request.marked[v].drawn_indices))
    cands = request.candidates
    try:
        vote = tally_votes(ballots, cands.points_world, top_m=cfg.top_m, depths_m=cands.depths_m)
    except NoVotesError as exc:
        failures.append(f"{target.name}: ray voting found no winner: {exc}")
        kp = KeypointResult(target, None, "failed", answers, lift, False, candidates=cands, ballots=tuple(ballots), failure=str(exc),
                            failure_reason=exc.reason)
        return KeypointOutcome(kp, tuple(failures))
    kp = KeypointResult(target, np.asarray(vote.point_world), "ray_voting", answers, lift, False, vote, cands, tuple(ballots),
                        confidence=CONFIDENCE["ray_voting"])
    return KeypointOutcome(kp, tuple(failures))


def fallback_request(capture: Capture, text: str, reference_view: str, keypoint: KeypointResult, request: VoteRequest | None,
                     cfg: GrounderConfig) -> FallbackRequest | None:
    """The fallback vote round of a keypoint whose ray voting found no winner: every view of the
    regular round (none cast a valid vote) again, its markers renumbered (`markers.renumbering`,
    seeded by keypoint and view), and every other view where at least MIN_PARTNER_MARKERS
    candidates can be drawn. None when there is no vote request or nobody to ask."""
    if request is None or keypoint.point_world is not None:
        return None
    rig, cands, target = capture.rig, request.candidates, keypoint.target
    renumbered: dict[str, MarkedView] = {}
    partners: dict[str, MarkedView] = {}
    queries: list[RayVoteQuery] = []
    for v in request.marked:
        numbers = renumbering(cands.num_candidates, seed=zlib.crc32(f"{target.name}/{v}".encode()))
        mv = draw_ray_candidates(capture.images[v], cands, v, numbers=numbers)
        if len(mv.markers) >= max(1, cfg.min_vote_markers):
            renumbered[v] = mv
    for v in cands.views:
        if v in request.marked:
            continue
        mv = draw_ray_candidates(capture.images[v], cands, v)
        if len(mv.markers) >= MIN_PARTNER_MARKERS:
            partners[v] = mv
    for v, mv in list(renumbered.items()) + list(partners.items()):
        queries.append(ray_vote_query(text, rig, v, mv, target, reference_view, cfg.top_m))
    if not queries:
        return None
    return FallbackRequest(target, renumbered, partners, tuple(queries))


def resolve_fallback(capture: Capture, reference_view: str, keypoint: KeypointResult, fallback: FallbackRequest | None,
                     fallback_answers: Sequence[Any], cfg: GrounderConfig) -> KeypointOutcome:
    """The first fallback in FALLBACKS that yields a point, for a keypoint without one (docs/grounding.md):

    1. revote_renumbered: the regular round's views, re-asked with renumbered markers, tallied;
    2. triangulation_below_tau: the lift, when at least two views support it and their rays span
       at least min_triangulation_angle_deg (only the support fell short of tau * M);
    3. reference_depth: the reference view's depth image at the reference answer (when the
       capture has one for that view);
    4. stereo_partner_vote: the tally with the views first asked in the fallback round (views
       that see the reference ray nearly end-on, such as the reference's stereo partner: coarse);
    5. narrow_triangulation: the lift's point whatever its angle (a narrow pair's depth);
    else the keypoint fails with failure_reason LiftError.reason and the trail of what was tried.
    """
    kp = keypoint
    if kp.point_world is not None:
        return KeypointOutcome(kp)
    target, lift = kp.target, kp.lift
    trail: list[str] = []
    re_ballots: list[Ballot] = []
    partner_ballots: list[Ballot] = []
    if fallback is not None:
        entries = [(v, mv, True) for v, mv in fallback.renumbered.items()] + [(v, mv, False) for v, mv in fallback.partners.items()]
        for (v, mv, is_re), ans in zip(entries, fallback_answers):
            if isinstance(ans, VLMError):
                trail.append(f"view '{v}': {'renumbered ' if is_re else ''}ray vote failed ({type(ans).__name__})")
                continue
            assert isinstance(ans, RayVoteAnswer)
            ranked = tuple(-1 if mv.index_of_shown(c) is None else int(mv.index_of_shown(c)) for c in ans.candidates)
            (re_ballots if is_re else partner_ballots).append(Ballot(v, ranked, mv.drawn_indices))
    cands = kp.candidates
    common = dict(candidates=cands, ballots=kp.ballots, fallback_ballots=tuple(re_ballots + partner_ballots),
                  renumbered_views=tuple(b.view for b in re_ballots), partner_views=tuple(b.view for b in partner_ballots))

    def found(name: str, point: np.ndarray, method: str, vote: VoteResult | None = None) -> KeypointOutcome:
        trail.append(f"{name}: point found")
        out = replace(kp, point_world=np.asarray(point, dtype=float), method=method, votes=vote, fallback=name,
                      confidence=CONFIDENCE[name], fallback_trail=tuple(trail), failure=None, failure_reason=None, **common)
        note = f"{target.name}: fell back to {name} (confidence {CONFIDENCE[name]:.1f}) after: " + "; ".join(trail[:-1])
        return KeypointOutcome(out, (note,))

    # 1. the regular round's views again, renumbered
    if cands is not None and re_ballots:
        regular = {b.view: b for b in kp.ballots}
        regular.update({b.view: b for b in re_ballots})
        try:
            vote = tally_votes(list(regular.values()), cands.points_world, top_m=cfg.top_m, depths_m=cands.depths_m)
            return found("revote_renumbered", vote.point_world, "ray_voting", vote)
        except NoVotesError as exc:
            trail.append(f"revote_renumbered: {exc}")
    else:
        trail.append("revote_renumbered: no view to re-ask")
    # 2. a wide triangulation that only fell short of tau * M
    if lift.ok and lift.support >= 2 and lift.triangulation_angle_deg >= cfg.min_triangulation_angle_deg:
        return found("triangulation_below_tau", lift.point_world, "triangulation")
    trail.append(
        f"triangulation_below_tau: support {lift.support}/{lift.num_views}, angle {lift.triangulation_angle_deg:.1f} deg"
        + ("" if lift.ok else f" ({lift.reason})")
    )
    # 3. the reference view's depth image
    depth = capture.depth.get(reference_view)
    ref_yx = kp.answers_yx_1000.get(reference_view)
    if depth is not None and ref_yx is not None:
        cam = capture.rig[reference_view]
        try:
            d = lift_pixel_with_depth(cam, cam.yx_1000_to_pixels(np.array(ref_yx, dtype=float).reshape(1, 2))[0], depth)
            return found("reference_depth", d.point_world, "depth")
        except DepthLiftError as exc:
            trail.append(f"reference_depth: {exc}")
    else:
        trail.append(f"reference_depth: no depth image of '{reference_view}'")
    # 4. the views first asked in the fallback round (the reference's stereo partner)
    if cands is not None and partner_ballots:
        everyone = {b.view: b for b in kp.ballots}
        everyone.update({b.view: b for b in re_ballots + partner_ballots})
        try:
            vote = tally_votes(list(everyone.values()), cands.points_world, top_m=cfg.top_m, depths_m=cands.depths_m)
            return found("stereo_partner_vote", vote.point_world, "ray_voting", vote)
        except NoVotesError as exc:
            trail.append(f"stereo_partner_vote: {exc}")
    else:
        trail.append("stereo_partner_vote: no other view to ask")
    # 5. the lift at any angle
    if lift.ok:
        return found("narrow_triangulation", lift.point_world, "triangulation")
    trail.append(f"narrow_triangulation: {lift.reason or 'no point'}")
    why = "; ".join(trail)
    out = replace(kp, fallback_trail=tuple(trail), failure=f"{kp.failure}; then every fallback failed: {why}" if kp.failure else why,
                  failure_reason=LiftError.reason, confidence=0.0, **common)
    return KeypointOutcome(out, (f"{target.name}: no fallback found a point: {why}",))


def conditioned_box_queries(
    text: str, rig: Rig, images: Mapping[str, QueryImage], grasp_point_world: np.ndarray, plan: PlanStage
) -> list[GraspAffordanceQuery]:
    """One box query per view, hinted with the lifted grasp point's projection (None off-image)."""
    queries = []
    for v in rig.names:
        proj = rig[v].project(np.asarray(grasp_point_world, dtype=float)[None, :])
        hint = None
        if proj.in_image[0]:
            hint = [float(x) for x in np.clip(rig[v].pixels_to_yx_1000(proj.uv_px)[0], 0, 1000)]
        queries.append(
            GraspAffordanceQuery(
                instruction=text, images=(images[v],), object_description=plan.manipulated.name,
                part_description=plan.part_description, hint_yx_1000=hint,
            )
        )
    return queries


def match_object(known: Sequence[KnownObject], point_world: np.ndarray, radius_m: float) -> KnownObject:
    """The movable known object whose surface is nearest (3,) `point_world`, within `radius_m`."""
    best: tuple[float, KnownObject] | None = None
    for obj in known:
        if obj.fixed:
            continue
        mesh = obj.mesh_world()
        _, dist, _ = trimesh.proximity.closest_point(mesh, np.asarray(point_world)[None, :])
        d = float(dist[0])
        if mesh.is_watertight and points_inside_mesh(mesh.vertices, mesh.faces, np.asarray(point_world)[None, :])[0]:
            d = 0.0
        if best is None or d < best[0]:
            best = (d, obj)
    if best is None or best[0] > radius_m:
        nearest = "none" if best is None else f"'{best[1].name}' at {best[0] * 100:.1f} cm"
        raise ObjectMatchError(f"no movable known object within {radius_m * 100:.0f} cm of the grasp point (nearest: {nearest})")
    return best[1]


def scene_geometry(known: Sequence[KnownObject], exclude: Sequence[str] = ()) -> SceneGeometry:
    """Refinement's scene: the table's top plane (from a 'table' object) and every other known object."""
    table_z = None
    bounds = None
    obstacles = []
    for obj in known:
        if obj.name in exclude:
            continue
        mesh = obj.mesh_world()
        if obj.category in TABLE_CATEGORIES or obj.name == "table":
            lo, hi = mesh.bounds
            table_z = float(hi[2]) if table_z is None else max(table_z, float(hi[2]))
            bounds = ((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])))
            continue
        obstacles.append(Obstacle(obj.name, mesh))
    return SceneGeometry(tuple(obstacles), table_z, bounds)
