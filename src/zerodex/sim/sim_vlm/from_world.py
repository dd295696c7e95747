"""Conversion of the simulated world's ground truth (`zerodex.sim.ground_truth`) into `SimTruth`.

Label maps keep the world's segmentation labels ((object, primary part) ids); a part's labels are
those of the pieces that make it up, including pieces that carry it as an extra part. A role
naming a group of several instances (the debris a broom sweeps) becomes one group surface whose
centre is the scenario's evaluation target and whose points aim at the mean of the visible
instances' centroids (each instance once, as in that target). Region parts ('opening', 'support')
aim at their projected centre. The task comes from the scenario's spec: mode, roles, the parts
its evaluation targets name, and (tool mode) its skill as the plan's recipe. The seed key holds the scenario, its seed and every object's pose.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zerodex.geometry.rig import Rig
from zerodex.sim.sim_vlm.errors import MissingGroundTruthError, SimVLMError
from zerodex.sim.sim_vlm.seed_key import SeedKey
from zerodex.sim.sim_vlm.truth import (
    LabelledView,
    ObjectSurfaces,
    SimTruth,
    SurfaceTruth,
    TaskTruth,
)

#: Category prefix of group surfaces (several instances answered as one), so that groups are
#: never confused with single objects of the same category.
GROUP_CATEGORY_PREFIX = "group:"


def truth_from_source(source: Any) -> SimTruth | None:
    """The `SimTruth` of a simulated scene; None when `source` carries no simulator ground truth.

    Accepted: a `SimTruth`; a scene with `.rig` and `.ground_truth()` (or a `.ground_truth`
    attribute), optionally `.scenario` / `.spec` (a `ScenarioSpec` or a registered scenario) and
    `.success()` / `.holding`; a simulated `Capture` (its scene.json names scenario and seed), whose
    scene is rebuilt (`zerodex.sim.rebuild`) and checked against the saved images. A capture
    without simulator ground truth raises `MissingGroundTruthError`.
    """
    if isinstance(source, SimTruth):
        return source
    if source is None or isinstance(source, (str, bytes, dict, list, tuple)):
        return None
    if hasattr(source, "images") and hasattr(source, "rig") and not hasattr(source, "ground_truth"):
        return _truth_from_capture(source)
    gt_attr = getattr(source, "ground_truth", None)
    rig = getattr(source, "rig", None)
    if gt_attr is None or not isinstance(rig, Rig):
        return None
    gt = gt_attr() if callable(gt_attr) else gt_attr
    spec = _spec_of(source, gt)
    success = _call_or_value(getattr(source, "success", None))
    if isinstance(success, dict):
        success = success.get("success")
    holding = _call_or_value(getattr(source, "holding", None))
    return truth_from_ground_truth(gt, rig, spec, success=success, holding=holding)


def truth_from_ground_truth(
    gt: Any, rig: Rig, spec: Any | None = None, *, success: bool | None = None, holding: str | None = None
) -> SimTruth:
    """`SimTruth` from a `GroundTruth` (views, objects, labels, roles, targets) and the rig it was rendered with.

    spec: the scenario's `ScenarioSpec` (looked up by `gt.scenario` when None); without one the
    truth has no task, so only the geometric queries can be answered.
    """
    source = f"scenario '{getattr(gt, 'scenario', '?')}' seed {getattr(gt, 'seed', '?')}"
    labels: tuple[tuple[str, str], ...] = tuple(tuple(lbl) for lbl in gt.labels)  # type: ignore[misc]
    label_index = {lbl: i for i, lbl in enumerate(labels)}
    views = []
    for cam_name, view in gt.views.items():
        if cam_name not in rig:
            raise SimVLMError(f"{source}: ground truth has view '{cam_name}' that the rig lacks ({', '.join(rig.names)})")
        views.append(LabelledView(rig[cam_name], np.asarray(view.labels_map)))
    objects: dict[str, ObjectSurfaces] = {}
    for name, obj in gt.objects.items():
        all_labels = tuple(sorted({lbl for part in obj.part_names for lbl in _part_labels(obj, part, label_index)}))
        if not all_labels:
            continue  # an object with no label (nothing of it can ever be seen)
        regions = {r.part for r in getattr(obj.model, "regions", ())}
        parts = {}
        for part in obj.part_names:
            part_labels = _part_labels(obj, part, label_index)
            if not part_labels:
                continue
            parts[part] = SurfaceTruth(
                name,
                part,
                part_labels,
                obj.part_centers_world[part],
                {c: v.visible_fraction.get((name, part), 0.0) for c, v in gt.views.items()},
                aim="region" if part in regions else "visible_centre",
                owner_labels=all_labels,
            )
        whole = SurfaceTruth(name, None, all_labels, obj.center_world, {c: _object_fraction(v, name, obj.part_names) for c, v in gt.views.items()})
        objects[name] = ObjectSurfaces(name, obj.category, whole, parts)
    task = None
    if spec is None:
        spec = _registered_spec(getattr(gt, "scenario", None))
    if spec is not None:
        task = _task(gt, spec, objects, success, holding)
    seed_key = SeedKey(
        scenario=str(getattr(gt, "scenario", "<memory>")),
        episode_seed=int(getattr(gt, "seed", 0)),
        T_world_obj={name: obj.T_world_obj for name, obj in gt.objects.items()},
    )
    return SimTruth(tuple(views), objects, task, source=source, seed_key=seed_key)


# ---------------------------------------------------------------------------- private
def _truth_from_capture(capture: Any) -> SimTruth:
    """Truth of a simulated capture by rebuilding its scene; `MissingGroundTruthError` otherwise."""
    where = getattr(capture, "source", "<capture>")
    doc = getattr(capture, "scene", None)
    if not doc or doc.get("format") != "zerodex-sim-scene":
        raise MissingGroundTruthError(
            f"sim: {where} is a capture without simulator ground truth (no scene.json from the simulator); the "
            "simulated VLM answers only for simulated scenes: use the gemini or openai backend for real captures"
        )
    from zerodex.sim.errors import SimError
    from zerodex.sim.rebuild import rebuild_scene

    try:
        scene = rebuild_scene(capture)
    except SimError as exc:
        raise MissingGroundTruthError(f"sim: cannot recover the simulator ground truth of {where}: {exc}") from None
    try:
        truth = truth_from_source(scene)
    finally:
        scene.close()
    assert truth is not None
    return truth


def _part_labels(obj: Any, part: str, label_index: dict[tuple[str, str], int]) -> tuple[int, ...]:
    model = obj.model
    primaries = {model.pieces[i].part for i in model.piece_indices(part)} if model is not None else {part}
    return tuple(sorted(label_index[(obj.name, p)] for p in primaries if (obj.name, p) in label_index))


def _object_fraction(view: Any, name: str, part_names: tuple[str, ...]) -> float:
    """Visible fraction of a whole object: its parts' fractions weighted by their unoccluded areas."""
    full = [view.unoccluded_px.get((name, p), 0) for p in part_names]
    if sum(full) == 0:
        return 0.0
    seen = sum(view.visible_fraction.get((name, p), 0.0) * n for p, n in zip(part_names, full))
    return float(min(1.0, seen / sum(full)))


def _task(gt: Any, spec: Any, objects: dict[str, ObjectSurfaces], success: bool | None, holding: str | None) -> TaskTruth:
    roles: dict[str, tuple[str, ...]] = {k: tuple(v) for k, v in gt.roles.items()}
    targets = spec.targets

    def target_part(key: str, default: str | None) -> str | None:
        return targets[key].part if key in targets else default

    def single(role: str) -> str | None:
        names = [n for n in roles.get(role, ()) if n in objects]
        if not names:
            return None
        if len(names) == 1:
            return names[0]
        return _group(objects, spec.roles.get(role, role), names, gt.targets_world, role)

    grasp_objects = [n for n in (targets["grasp"].objects if "grasp" in targets else []) if n in objects]
    grasped = grasp_objects[0] if grasp_objects else None
    instruction = gt.instruction or spec.instructions[0]
    destination = single("destination")
    subtasks = tuple(spec.steps)
    if spec.mode == "tool":
        tool = grasped or single("tool")
        if tool is None:
            raise SimVLMError(f"scenario '{spec.name}': tool mode but no tool object in the scene")
        target = single("target") or destination
        if target is None:
            raise SimVLMError(f"scenario '{spec.name}': tool mode needs a target or a destination")
        apply_default = target_part("destination", None) if target == destination else None
        apply_part = target_part("tool_action", apply_default)
        from zerodex.sim.scenarios.spec import skill_ends_at_destination

        return TaskTruth(
            instruction=instruction,
            mode="tool",
            tool=tool,
            target=target,
            destination=destination if destination != target else None,
            grasp_part=target_part("grasp", "grasp"),
            tip_part=target_part("functional_tip", "functional_tip"),
            apply_part=_part_or_none(objects, target, apply_part),
            place_part=_part_or_none(objects, destination, target_part("destination", None)),
            final_step="HOLD",
            ends_at_destination=destination is not None and destination != target and skill_ends_at_destination(spec),
            recipe=getattr(spec, "skill", None),
            subtasks=subtasks,
            success=success,
            holding=holding,
        )
    target = grasped or single("target")
    if target is None:
        raise SimVLMError(f"scenario '{spec.name}': pick mode but no target object in the scene")
    return TaskTruth(
        instruction=instruction,
        mode="pick",
        target=target,
        destination=destination,
        grasp_part=target_part("grasp", "grasp"),
        place_part=_part_or_none(objects, destination, target_part("destination", None)),
        final_step="RELEASE",
        subtasks=subtasks,
        success=success,
        holding=holding,
    )


def _group(objects: dict[str, ObjectSurfaces], group: str, names: list[str], targets_world: dict, role: str) -> str:
    """Add (once) a group surface over several instances; returns its name (the scenario group name)."""
    if group in objects:
        return group
    members = [objects[n] for n in names]
    part_names = set.intersection(*(set(m.parts) for m in members))
    centre_of_target = {"target": "tool_action", "destination": "destination"}.get(role)
    parts = {}
    for part in sorted(part_names):
        surfaces = [m.parts[part] for m in members]
        centre = np.mean([s.centre_world for s in surfaces], axis=0)
        labels = tuple(sorted({lbl for s in surfaces for lbl in s.labels}))
        instance_labels = tuple(s.labels for s in surfaces)
        parts[part] = SurfaceTruth(group, part, labels, centre, _mean_fraction(surfaces), aim="centroid", members=instance_labels)
    wholes = [m.whole for m in members]
    centre = targets_world.get(centre_of_target) if centre_of_target else None
    if centre is None:
        centre = np.mean([w.centre_world for w in wholes], axis=0)
    labels = tuple(sorted({lbl for w in wholes for lbl in w.labels}))
    whole = SurfaceTruth(group, None, labels, np.asarray(centre), _mean_fraction(wholes), aim="centroid", members=tuple(w.labels for w in wholes))
    objects[group] = ObjectSurfaces(group, GROUP_CATEGORY_PREFIX + members[0].category, whole, parts)
    return group


def _mean_fraction(surfaces: list[SurfaceTruth]) -> dict[str, float]:
    views = set().union(*(s.visible_fraction.keys() for s in surfaces))
    return {v: float(np.mean([s.fraction_in(v) for s in surfaces])) for v in views}


def _part_or_none(objects: dict[str, ObjectSurfaces], name: str | None, part: str | None) -> str | None:
    if name is None or part is None:
        return None
    return part if part in objects[name].parts else None


def _spec_of(source: Any, gt: Any) -> Any | None:
    for attr in ("spec", "scenario"):
        value = getattr(source, attr, None)
        if value is None:
            continue
        if hasattr(value, "mode") and hasattr(value, "targets"):
            return value
        if hasattr(value, "spec"):
            return value.spec
        if isinstance(value, str):
            return _registered_spec(value)
    return _registered_spec(getattr(gt, "scenario", None))


def _registered_spec(name: str | None) -> Any | None:
    if not name:
        return None
    from zerodex.sim.errors import SimError
    from zerodex.sim.scenarios import get_scenario

    try:
        return get_scenario(name).spec
    except SimError:
        return None


def _call_or_value(value: Any) -> Any:
    return value() if callable(value) else value
