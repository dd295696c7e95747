"""The simulated VLM's answer to each query kind, computed from ground truth and a noise profile.

`answer_query(truth, profile, seed, query)` dispatches on `query.kind`. Each random decision
draws from its own stream `query_rng(seed, seed key, kind, view, what)`, the seed key being the
scene's scenario, episode seed and rounded object poses (`seed_key`), so answers are reproducible,
independent of the order and concurrency of calls and of how the scene was rendered; views are
answered independently.
"""

from __future__ import annotations

import numpy as np

from zerodex.sim.sim_vlm.errors import SimVLMError
from zerodex.sim.sim_vlm.plans import (
    StepSpec,
    describe_surface,
    plan_steps,
    resolve_surface,
    step_geometric_meaning,
    step_moving_description,
)
from zerodex.sim.sim_vlm.pointing import (
    PointOutcome,
    box_in_view,
    clip_to_image,
    point_in_view,
    ray_votes,
)
from zerodex.sim.sim_vlm.profile import NoiseProfile
from zerodex.sim.sim_vlm.rng import query_rng
from zerodex.sim.sim_vlm.truth import LabelledView, SimTruth, SurfaceTruth, TaskTruth
from zerodex.vlm.queries import (
    GraspAffordanceAnswer,
    GraspAffordanceQuery,
    LocatedPoint,
    LongHorizonAnswer,
    LongHorizonQuery,
    PlanStep,
    PointsAnswer,
    RayVoteAnswer,
    RayVoteQuery,
    ReferencePointsQuery,
    RoleObject,
    RolesPlanAnswer,
    RolesPlanQuery,
    ViewDescription,
    ViewPointsQuery,
    VLMAnswer,
    VLMQuery,
)


def answer_query(truth: SimTruth, profile: NoiseProfile, seed: int, query: VLMQuery) -> VLMAnswer:
    """The simulated answer to `query` (any kind of `zerodex.vlm.queries`)."""
    for view in query.view_names:
        truth.view(view)  # unknown views fail here, naming the known ones
    if isinstance(query, RolesPlanQuery):
        return answer_roles_plan(truth, profile, seed, query)
    if isinstance(query, (ReferencePointsQuery, ViewPointsQuery)):
        return answer_points(truth, profile, seed, query)
    if isinstance(query, RayVoteQuery):
        return answer_ray_vote(truth, profile, seed, query)
    if isinstance(query, GraspAffordanceQuery):
        return answer_grasp_affordance(truth, profile, seed, query)
    if isinstance(query, LongHorizonQuery):
        return answer_long_horizon(truth, profile, query)
    raise SimVLMError(f"the simulated VLM cannot answer queries of kind {query.kind!r}")


def _rng(seed: int, truth: SimTruth, *identity: object) -> np.random.Generator:
    """The stream of one random decision: the VLM's seed, the scene's seed key (scenario, episode
    seed, rounded object poses) and what is decided (query kind, view, what is drawn)."""
    return query_rng(seed, truth.seed_key.digest, *identity)


# -------------------------------------------------------------------------------- points


def confused_surface(truth: SimTruth, profile: NoiseProfile, surface: SurfaceTruth, rng: np.random.Generator) -> SurfaceTruth:
    """`surface`, or with probability `distractor.probability` the same part of a same-category distractor.

    Draws: one uniform, then one integer, always (the integer picks among the distractors).
    """
    u = rng.random()
    pick = int(rng.integers(0, 1 << 30))
    others = [d for d in truth.distractors(surface.object_name) if surface.part_name is None or surface.part_name in truth.object(d).parts]
    if not others or u >= profile.distractor.probability:
        return surface
    return truth.object(others[pick % len(others)]).surface(surface.part_name)


def forced_point(view: LabelledView, surface: SurfaceTruth, profile: NoiseProfile, rng: np.random.Generator) -> PointOutcome:
    """A point that is never null (the reference view must get one): where the occlusion rule says
    null, the model points at the surface's projected centre, clipped into the image (the image
    centre when the surface is behind the camera), with the same pointing noise."""
    out = point_in_view(view, surface, profile, rng)
    if out.uv_px is not None:
        return out
    cam = view.camera
    proj = cam.project(surface.centre_world[None, :])
    if bool(proj.in_front[0]):
        aimed = clip_to_image(np.rint(proj.uv_px[0]), cam)
    else:
        aimed = np.array([(cam.width - 1) / 2.0, (cam.height - 1) / 2.0])
    aimed = np.clip(aimed, [0, 0], [cam.width - 1, cam.height - 1])
    noise = rng.standard_normal(2) * profile.point_sigma_px(cam.width, cam.height)
    return PointOutcome(clip_to_image(aimed + noise, cam), aimed, "surface_at_centre", view.label_at(aimed))


def answer_points(truth: SimTruth, profile: NoiseProfile, seed: int, query: ReferencePointsQuery | ViewPointsQuery) -> PointsAnswer:
    """Each target's point in the query's one view; nulls only for `view_points`.

    The distractor confusion is drawn once per query and object, so all points of a confused
    object move to the same distractor in this view.
    """
    view = truth.view(query.view)
    forced = isinstance(query, ReferencePointsQuery)
    swapped: dict[str, str] = {}
    points = []
    for target in query.targets:
        surface = resolve_surface(truth, target.description, target.label, target.step_index)
        if surface.object_name not in swapped:
            rng = _rng(seed, truth, query.kind, view.name, "distractor", surface.object_name)
            swapped[surface.object_name] = confused_surface(truth, profile, surface, rng).object_name
        other = truth.object(swapped[surface.object_name])
        if surface.part_name is None or surface.part_name in other.parts:
            surface = other.surface(surface.part_name)
        rng = _rng(seed, truth, query.kind, view.name, "point", target.name, surface.key)
        out = forced_point(view, surface, profile, rng) if forced else point_in_view(view, surface, profile, rng)
        yx = out.yx_1000(view.camera)
        points.append(LocatedPoint(name=target.name, point=None if yx is None else [yx[0], yx[1]]))
    return PointsAnswer(points=points)


def answer_ray_vote(truth: SimTruth, profile: NoiseProfile, seed: int, query: RayVoteQuery) -> RayVoteAnswer:
    """Up to min(query.top_m, profile top_m) markers nearest the noisy visible centre of the target."""
    view = truth.view(query.view)
    target = query.target
    surface = resolve_surface(truth, target.description, target.label, target.step_index)
    surface = confused_surface(truth, profile, surface, _rng(seed, truth, query.kind, view.name, "distractor", target.name))
    out = point_in_view(view, surface, profile, _rng(seed, truth, query.kind, view.name, "aim", target.name, surface.key))
    markers_yx = np.array([m.yx_1000 for m in query.markers], dtype=np.float64)
    markers_uv = view.camera.yx_1000_to_pixels(markers_yx)
    indices = np.array(query.candidate_indices)
    top_m = min(query.top_m, profile.ray_vote.top_m)
    votes = ray_votes(out.uv_px, markers_uv, indices, None, view.camera, top_m)
    what = describe_surface(surface.object_name, surface.part_name)
    if not votes:
        reasoning = f"{what} is not visible in this view, so no marker lies on it."
    else:
        listed = ", ".join(str(v) for v in votes)
        reasoning = f"Markers {listed} are the ones closest to the visible centre of {what}, best first."
    return RayVoteAnswer(reasoning=reasoning, candidates=list(votes))


def answer_grasp_affordance(
    truth: SimTruth, profile: NoiseProfile, seed: int, query: GraspAffordanceQuery
) -> GraspAffordanceAnswer:
    """Point and box of the asked part in the query's view, consistent with each other (both or null).

    With a hint (the projected lifted grasp point): when the pixel under it shows the asked
    object, there is no distractor confusion; when it shows another object of the same category,
    the answer is for that object's part (a wrong lift misleads the model); otherwise the hint is
    ignored.
    """
    view = truth.view(query.view)
    text = f"{query.part_description} || {query.object_description}"
    surface = _affordance_surface(truth, query)
    hinted = _object_at_hint(truth, view, query.hint_yx_1000)
    if hinted == surface.object_name:
        pass  # the hint lies on the asked object: no confusion with a distractor
    elif hinted is not None and _same_part_of(truth, hinted, surface) is not None:
        surface = _same_part_of(truth, hinted, surface)  # type: ignore[assignment]
    else:
        surface = confused_surface(truth, profile, surface, _rng(seed, truth, query.kind, view.name, "distractor", text))
    out = point_in_view(view, surface, profile, _rng(seed, truth, query.kind, view.name, "point", text, surface.key))
    box = box_in_view(view, out, surface, truth.label_groups, profile, _rng(seed, truth, query.kind, view.name, "box", text, surface.key))
    yx = out.yx_1000(view.camera)
    what = describe_surface(surface.object_name, surface.part_name)
    if yx is None or box is None:
        return GraspAffordanceAnswer(description=f"{what} is not visible in this view", point=None, box_2d=None)
    return GraspAffordanceAnswer(description=what, point=[yx[0], yx[1]], box_2d=list(box))


def _object_at_hint(truth: SimTruth, view: LabelledView, hint_yx_1000: list[float] | None) -> str | None:
    """Name of the object whose surface is seen at the hint pixel, or None (no hint, nothing labelled)."""
    if hint_yx_1000 is None:
        return None
    uv = view.camera.yx_1000_to_pixels(np.array([hint_yx_1000], dtype=np.float64))[0]
    if not bool(view.camera.contains_pixels(uv[None, :])[0]):
        return None
    seen = truth.surface_by_label(view.label_at(uv))
    return None if seen is None else seen.object_name


def _same_part_of(truth: SimTruth, other: str, surface: SurfaceTruth) -> SurfaceTruth | None:
    """`surface`'s part on object `other` when `other` has the same category and that part, else None."""
    obj, asked = truth.object(other), truth.object(surface.object_name)
    if obj.category != asked.category or (surface.part_name is not None and surface.part_name not in obj.parts):
        return None
    return obj.surface(surface.part_name)


def _affordance_surface(truth: SimTruth, query: GraspAffordanceQuery) -> SurfaceTruth:
    """The part named by the part description on the object named by the object description."""
    obj_surface = resolve_surface(truth, query.object_description, "GRASP")
    obj = truth.object(obj_surface.object_name)
    try:
        part = resolve_surface(truth, f"{obj.name} {query.part_description}", "GRASP")
    except SimVLMError:
        part = obj.whole
    if part.object_name == obj.name and part.part_name is not None:
        return part
    task = truth.task
    if task is not None and task.grasp_part in obj.parts:
        return obj.surface(task.grasp_part)
    return obj.whole


# -------------------------------------------------------------------------------- roles and plan


def answer_roles_plan(truth: SimTruth, profile: NoiseProfile, seed: int, query: RolesPlanQuery) -> RolesPlanAnswer:
    """Roles, best view and plan from the scenario's task, with the profile's injected plan errors.

    Best view: the view (among the query's) where the grasped object's grasp part is most
    visible. Errors, each drawn once per query: the other mode's plan, two roles swapped, another
    view named best.
    """
    task = _require_task(truth)
    views = query.view_names
    rng = _rng(seed, truth, query.kind, views, "plan_errors")
    u_mode, u_swap, u_view = rng.random(3)
    pick_other_view = int(rng.integers(0, 1 << 30))
    threshold = profile.occlusion.visible_fraction_threshold

    mode = task.mode
    tool, target, destination = task.tool, task.target, task.destination
    if u_mode < profile.plan.wrong_mode_probability:
        mode = "pick" if task.mode == "tool" else "tool"
        if mode == "tool" and tool is None:
            tool = next((n for n in truth.objects if n not in (target, destination)), None)
            if tool is None:
                mode = task.mode
    if mode == "pick":
        tool = None
    if u_swap < profile.plan.swap_roles_probability:
        if mode == "tool" and tool is not None:
            tool, target = target, tool
        elif destination is not None:
            target, destination = destination, target
    shown = TaskTruth(
        instruction=task.instruction,
        mode=mode,  # type: ignore[arg-type]
        target=target,
        tool=tool,
        destination=destination,
        grasp_part=task.grasp_part,
        tip_part=task.tip_part,
        apply_part=task.apply_part,
        place_part=task.place_part,
        final_step=task.final_step,
        ends_at_destination=task.ends_at_destination and mode == task.mode,
    )
    steps = [_checked_step(truth, s) for s in plan_steps(shown)]

    grasped = truth.object(shown.manipulated)
    grasp_surface = grasped.parts.get(task.grasp_part or "", grasped.whole)
    fractions = [grasp_surface.fraction_in(v) for v in views]
    best_i = int(np.argmax(fractions))
    reason = f"{describe_surface(grasp_surface.object_name, grasp_surface.part_name)} is most visible there ({fractions[best_i]:.0%} visible)"
    if len(views) > 1 and u_view < profile.plan.wrong_best_view_probability:
        others = [i for i in range(len(views)) if i != best_i]
        best_i = others[pick_other_view % len(others)]
        reason = f"{describe_surface(grasp_surface.object_name, grasp_surface.part_name)} looks clearest there"

    def role(name: str | None) -> RoleObject | None:
        if name is None:
            return None
        whole = truth.object(name).whole
        return RoleObject(name=name, visible_in=[v for v in views if whole.fraction_in(v) >= threshold])

    recipe = task.recipe if (task.recipe is None or not query.recipes or task.recipe in query.recipes) else None
    return RolesPlanAnswer(
        view_descriptions=[ViewDescription(view=v, description=_describe_view(truth, v, threshold)) for v in views],
        need_tool=mode == "tool",
        tool=role(tool),
        target=role(target),
        destination=role(destination),
        best_view=views[best_i],
        best_view_reason=reason,
        recipe=recipe,
        plan=[
            PlanStep(
                label=s.label,  # type: ignore[arg-type]
                moving_ref_kind=s.moving_ref_kind,  # type: ignore[arg-type]
                moving_ref_description=step_moving_description(s),
                geometric_meaning=step_geometric_meaning(s),
            )
            for s in steps
        ],
    )


def _checked_step(truth: SimTruth, step: StepSpec) -> StepSpec:
    """The step with part names the objects really have (a missing part means the whole object)."""
    obj = truth.object(step.object_name)
    mover = truth.object(step.moving_object)
    part = step.part_name if step.part_name in obj.parts else None
    moving_part = step.moving_part if step.moving_part in mover.parts else None
    return StepSpec(step.label, step.moving_ref_kind, step.moving_object, moving_part, step.object_name, part)


def _describe_view(truth: SimTruth, view: str, threshold: float) -> str:
    seen, partly = [], []
    for obj in truth.objects.values():
        frac = obj.whole.fraction_in(view)
        if frac >= threshold:
            seen.append(f"{obj.name} ({obj.category})")
        elif frac > 0.0:
            partly.append(f"{obj.name} ({obj.category})")
    text = "Shows " + (", ".join(seen) if seen else "none of the task's objects clearly")
    if partly:
        text += "; partly hidden or cut off: " + ", ".join(partly)
    return text + "."


def _require_task(truth: SimTruth) -> TaskTruth:
    if truth.task is None:
        raise SimVLMError(f"{truth.source}: the ground truth has no task (scenario roles), so no plan can be answered")
    return truth.task


# -------------------------------------------------------------------------------- long horizon


def answer_long_horizon(truth: SimTruth, profile: NoiseProfile, query: LongHorizonQuery) -> LongHorizonAnswer:
    """Subtask queue and decision from the scenario's subtasks and its success check (no noise).

    plan: all subtasks (the instruction itself when the scenario has none), "continue".
    verify: success -> "continue" with the remaining subtasks, or "done" when none remain;
    failure -> "retry" the current subtask while the retry budget lasts, then "replan".
    """
    task = _require_task(truth)
    views = query.view_names
    threshold = profile.occlusion.visible_fraction_threshold
    scene = " ".join(f"{v}: {_describe_view(truth, v, threshold)}" for v in views)
    queue = list(task.subtasks) or [task.instruction]
    if query.phase == "plan":
        return LongHorizonAnswer(scene=scene, holding=task.holding, status="not started", tasks=queue, decision="continue")
    done = set(query.completed)
    remaining = [t for t in queue if t not in done and t != query.current_task]
    current = query.current_task or (remaining[0] if remaining else task.instruction)
    if task.success is None:
        raise SimVLMError(f"{truth.source}: the scenario's success state is unknown, so the attempt cannot be verified")
    if task.success:
        decision = "continue" if remaining else "done"
        return LongHorizonAnswer(scene=scene, holding=task.holding, status=f"succeeded: {current}", tasks=remaining, decision=decision)
    tasks = [current] + [t for t in remaining if t != current]
    decision = "retry" if query.retries_used < query.retry_budget else "replan"
    return LongHorizonAnswer(scene=scene, holding=task.holding, status=f"failed: {current}", tasks=tasks, decision=decision)
