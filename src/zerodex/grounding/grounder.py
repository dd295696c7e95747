"""The Grounder: stages 1 to 6 of the pipeline, from a capture and an instruction to 3D keypoints.

Queries are scheduled by dependency, not by stage number:

    round 1  roles and plan (every view)
    round 2  reference-view points + per-view points of every other view (+ plan-only affordance
             boxes), all concurrently: they depend only on the plan
    lift     robust triangulation per keypoint; accepted when support >= tau * M
    round 3  ray votes for keypoints whose triangulation was not accepted (+ affordance boxes
             conditioned on the projected lifted grasp point), all concurrently
    then     affordance region on the manipulated object's mesh, collision-aware refinement

The Grounder depends only on the capture (rig, images, optional depth), the known objects
(meshes and poses) and a `VLMBackend`; it never reads simulator ground truth.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np
import trimesh

from zerodex.capture import Capture
from zerodex.geometry.rays import RayCandidates, ray_candidates
from zerodex.geometry.robust_lift import LiftResult, accepted, robust_lift
from zerodex.grounding.affordance import AffordanceRegion, AffordanceView, vote_affordance_region
from zerodex.grounding.errors import (
    GroundingError,
    LiftError,
    NoCollisionFreePlacementError,
    NoVotesError,
    ObjectMatchError,
    PlanError,
)
from zerodex.grounding.markers import MarkedView, draw_ray_candidates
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
    RolesPlanAnswer,
    RolesPlanQuery,
    ViewPointsQuery,
    point_targets_from_plan,
)

AffordanceMode = Literal["conditioned", "plan_only", "off"]
#: Object categories treated as the static support surface when no category says "table".
TABLE_CATEGORIES = ("table",)


@dataclass(frozen=True)
class GrounderConfig:
    """Parameters of grounding (defaults: the paper's values).

    tau_frac: triangulation is accepted when its support reaches tau_frac * M views, and
    min_triangulation_angle_deg: when the supporting views' rays also span at least this angle at
    the point (the paper has no such test; without it two views of a narrow stereo pair can agree
    on a point whose depth is off by decimetres, and the lift is wrongly accepted).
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
    min_triangulation_angle_deg: float = 10.0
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

    method: "triangulation" (support reached tau), "ray_voting" (the fallback), or "failed".
    answers_yx_1000: view -> the VLM's [y, x] in 0..1000 on that view, or None (null answer / error).
    lift: the robust lift over all answers; votes: the tally when ray voting ran.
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
    failure: str | None = None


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
        cfg = self.config
        text = (instruction or capture.instruction or "").strip()
        if not text:
            raise GroundingError(f"{capture.source}: no instruction given and the capture has none")
        rig = capture.rig
        views = rig.names
        images = {name: QueryImage(name, pixels=capture.images[name]) for name in views}
        rounds: list[dict[str, Any]] = []
        failures: list[str] = []

        # ---- round 1: roles and plan
        t0 = time.perf_counter()
        try:
            plan = await self.backend.ask(RolesPlanQuery(instruction=text, images=tuple(images[v] for v in views)))
        except VLMError as exc:
            raise PlanError(f"reference grounding (roles and plan) failed: {exc}") from exc
        rounds.append({"round": 1, "queries": ["roles_plan"], "calls": 1, "wall_s": time.perf_counter() - t0})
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
        others = [v for v in views if v != ref_view]

        # ---- round 2: reference points, per-view points (and plan-only affordance boxes)
        t0 = time.perf_counter()
        round2: list[Any] = [ReferencePointsQuery(instruction=text, images=(images[ref_view],), targets=targets)]
        round2 += [ViewPointsQuery(instruction=text, images=(images[v],), targets=targets, reference_view=ref_view) for v in others]
        part_desc = grasp_target.description if grasp_target else "the part the hand should hold"
        if cfg.affordance == "plan_only":
            round2 += [
                GraspAffordanceQuery(instruction=text, images=(images[v],), object_description=manip.name, part_description=part_desc)
                for v in views
            ]
        answers2 = await self.backend.ask_many(round2, return_errors=True)
        rounds.append({"round": 2, "queries": sorted({q.kind for q in round2}), "calls": len(round2), "wall_s": time.perf_counter() - t0})
        ref_answer = answers2[0]
        if isinstance(ref_answer, VLMError):
            raise PlanError(f"reference view '{ref_view}': localization failed: {ref_answer}")
        per_view: dict[str, PointsAnswer | None] = {ref_view: ref_answer}
        for v, ans in zip(others, answers2[1 : 1 + len(others)]):
            if isinstance(ans, VLMError):
                failures.append(f"view '{v}': point localization failed ({type(ans).__name__}); treated as null")
                per_view[v] = None
            else:
                per_view[v] = ans
        boxes_plan_only = answers2[1 + len(others) :]

        # ---- lift every keypoint
        lifted: dict[str, tuple[dict[str, tuple[float, float] | None], LiftResult, bool]] = {}
        for target in targets:
            answers: dict[str, tuple[float, float] | None] = {}
            observations: dict[str, np.ndarray | None] = {}
            for v in views:
                ans = per_view.get(v)
                yx = None if ans is None else ans.by_name().get(target.name)
                answers[v] = None if yx is None else (float(yx[0]), float(yx[1]))
                observations[v] = None if yx is None else rig[v].yx_1000_to_pixels(np.array(yx, dtype=float).reshape(1, 2))[0]
            lift = robust_lift(rig, observations, epsilon_px=cfg.epsilon_px)
            lifted[target.name] = (answers, lift, accepted(lift, cfg.tau_frac, cfg.min_triangulation_angle_deg))

        # ---- round 3: ray votes for unaccepted keypoints (+ conditioned affordance boxes)
        t0 = time.perf_counter()
        round3: list[Any] = []
        vote_slots: list[tuple[str, str]] = []
        candidates_by_kp: dict[str, RayCandidates] = {}
        marked: dict[str, dict[str, MarkedView]] = {}
        for target in targets:
            answers, lift, ok = lifted[target.name]
            if ok or not others:
                continue
            ref_yx = answers[ref_view]
            assert ref_yx is not None  # the reference answer has no nulls
            uv_ref = rig[ref_view].yx_1000_to_pixels(np.array(ref_yx, dtype=float).reshape(1, 2))[0]
            cands = ray_candidates(
                rig, ref_view, uv_ref, min_depth_m=cfg.min_depth_m, max_depth_m=cfg.max_depth_m, step_m=cfg.depth_step_m
            )
            candidates_by_kp[target.name] = cands
            marked[target.name] = {}
            for v in others:
                mv = draw_ray_candidates(capture.images[v], cands, v)
                if len(mv.markers) < max(1, cfg.min_vote_markers):
                    continue
                marked[target.name][v] = mv
                markers = tuple(
                    Marker(index=m.index, yx_1000=[float(x) for x in np.clip(rig[v].pixels_to_yx_1000(np.array(m.uv_px, dtype=float).reshape(1, 2))[0], 0, 1000)])
                    for m in mv.markers
                )
                round3.append(
                    RayVoteQuery(
                        instruction=text,
                        images=(QueryImage(v, pixels=mv.image, overlay="markers"),),
                        target=target,
                        markers=markers,
                        top_m=cfg.top_m,
                        reference_view=ref_view,
                    )
                )
                vote_slots.append((target.name, v))
        # Conditioned boxes need the lifted grasp point: when triangulation gave it, they go out
        # together with the votes; when the grasp point itself needs voting, in a round after.
        grasp_lift_point = None
        if grasp_target is not None and lifted[grasp_target.name][2]:
            grasp_lift_point = lifted[grasp_target.name][1].point_world
        conditioned_early = cfg.affordance == "conditioned" and grasp_lift_point is not None
        cond_queries = self._conditioned_queries(text, rig, images, views, grasp_lift_point, manip.name, part_desc) if conditioned_early else []
        n_vote_queries = len(round3)
        batch = round3 + cond_queries
        answers_batch = await self.backend.ask_many(batch, return_errors=True) if batch else []
        answers3, conditioned_answers = answers_batch[:n_vote_queries], answers_batch[n_vote_queries:]
        if batch:
            kinds = (["ray_vote"] if n_vote_queries else []) + (["grasp_affordance"] if cond_queries else [])
            rounds.append({"round": 3, "queries": kinds, "calls": len(batch), "wall_s": time.perf_counter() - t0})

        keypoints: list[KeypointResult] = []
        for target in targets:
            answers, lift, ok = lifted[target.name]
            if ok:
                keypoints.append(KeypointResult(target, np.asarray(lift.point_world), "triangulation", answers, lift, True))
                continue
            cands = candidates_by_kp.get(target.name)
            if cands is None:
                reason = f"triangulation not accepted (support {lift.support}/{lift.num_views}) and no other view to vote"
                keypoints.append(KeypointResult(target, None, "failed", answers, lift, False, failure=reason))
                failures.append(f"{target.name}: {reason}")
                continue
            ballots = []
            for (kp_name, v), ans in zip(vote_slots, answers3):
                if kp_name != target.name:
                    continue
                if isinstance(ans, VLMError):
                    failures.append(f"{target.name}: view '{v}': ray vote failed ({type(ans).__name__})")
                    continue
                assert isinstance(ans, RayVoteAnswer)
                ballots.append(Ballot(v, tuple(ans.candidates), marked[target.name][v].drawn_indices))
            try:
                vote = tally_votes(ballots, cands.points_world, top_m=cfg.top_m, depths_m=cands.depths_m)
            except NoVotesError as exc:
                keypoints.append(
                    KeypointResult(target, None, "failed", answers, lift, False, candidates=cands, ballots=tuple(ballots), failure=str(exc))
                )
                failures.append(f"{target.name}: ray voting found no winner: {exc}")
                continue
            keypoints.append(
                KeypointResult(target, np.asarray(vote.point_world), "ray_voting", answers, lift, False, vote, cands, tuple(ballots))
            )
        grasp_kp = next((k for k in keypoints if k.target.label == "GRASP"), None)
        if grasp_lift_point is None and grasp_kp is not None:
            grasp_lift_point = grasp_kp.point_world
        if cfg.affordance == "conditioned" and not conditioned_early and grasp_lift_point is not None:
            t0 = time.perf_counter()
            cond_queries = self._conditioned_queries(text, rig, images, views, grasp_lift_point, manip.name, part_desc)
            conditioned_answers = await self.backend.ask_many(cond_queries, return_errors=True)
            rounds.append({"round": len(rounds) + 1, "queries": ["grasp_affordance"], "calls": len(cond_queries), "wall_s": time.perf_counter() - t0})

        # ---- the manipulated object, the affordance region
        known = list(known_objects)
        manip_obj = None
        if grasp_lift_point is not None and known:
            try:
                manip_obj = match_object(known, np.asarray(grasp_lift_point), cfg.object_match_radius_m)
            except ObjectMatchError as exc:
                failures.append(str(exc))
        affordance = None
        if cfg.affordance != "off":
            box_answers = boxes_plan_only if cfg.affordance == "plan_only" else conditioned_answers
            affordance = self._affordance(capture, views, box_answers, manip_obj, known, failures)

        # ---- collision-aware refinement of placement and terminal points
        refinements: list[RefinementResult] = []
        if cfg.refine:
            refinements = self._refine(plan, keypoints, manip_obj, known, failures)

        return GroundingResult(
            instruction=text,
            views=views,
            plan=plan,
            mode="tool" if plan.need_tool else "pick",
            reference_view=ref_view,
            keypoints=tuple(keypoints),
            manipulated_object=None if manip_obj is None else manip_obj.name,
            affordance=affordance,
            refinements=tuple(refinements),
            rounds=tuple(rounds),
            marked_views=marked,
            failures=tuple(failures),
        )

    # ------------------------------------------------------------------------ stages 5 and 6
    @staticmethod
    def _conditioned_queries(text, rig, images, views, grasp_point_world, object_description, part_description) -> list[GraspAffordanceQuery]:
        """One box query per view, hinted with the lifted grasp point's projection (None off-image)."""
        queries = []
        for v in views:
            proj = rig[v].project(np.asarray(grasp_point_world, dtype=float)[None, :])
            hint = None
            if proj.in_image[0]:
                hint = [float(x) for x in np.clip(rig[v].pixels_to_yx_1000(proj.uv_px)[0], 0, 1000)]
            queries.append(
                GraspAffordanceQuery(
                    instruction=text, images=(images[v],), object_description=object_description,
                    part_description=part_description, hint_yx_1000=hint,
                )
            )
        return queries

    def _affordance(
        self,
        capture: Capture,
        views: tuple[str, ...],
        box_answers: list[Any],
        manip_obj: KnownObject | None,
        known: list[KnownObject],
        failures: list[str],
    ) -> AffordanceResult:
        mode = self.config.affordance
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
            region = vote_affordance_region(manip_obj.mesh_world(), aviews, occluders, tau=self.config.affordance_tau)
        except GroundingError as exc:
            failures.append(f"affordance: {exc}")
            return AffordanceResult(mode, boxes, None, manip_obj.name, f"{exc.reason}: {exc}")
        return AffordanceResult(mode, boxes, region, manip_obj.name)

    def _refine(
        self,
        plan: RolesPlanAnswer,
        keypoints: list[KeypointResult],
        manip_obj: KnownObject | None,
        known: list[KnownObject],
        failures: list[str],
    ) -> list[RefinementResult]:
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


def match_object(known: Sequence[KnownObject], point_world: np.ndarray, radius_m: float) -> KnownObject:
    """The movable known object whose surface is nearest (3,) `point_world`, within `radius_m`."""
    best: tuple[float, KnownObject] | None = None
    for obj in known:
        if obj.fixed:
            continue
        mesh = obj.mesh_world()
        _, dist, _ = trimesh.proximity.closest_point(mesh, np.asarray(point_world)[None, :])
        d = float(dist[0])
        if mesh.is_watertight and mesh.contains(np.asarray(point_world)[None, :])[0]:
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
