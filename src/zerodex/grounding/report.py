"""The run directory of a grounding: `grounding.json` (schema in docs/grounding.md) and pictures.

    grounding.json         every primitive's world point, method, fallback and confidence, support,
                           per-view answers, votes, the affordance region, refinement moves, VLM
                           rounds and call summary
    log.txt                the rounds (fallback rounds marked) and how each keypoint got its point
    overlays/<view>.png    VLM answers and reprojected 3D keypoints on each view
    markers/<kp>/<view>.png  the numbered ray-voting candidates shown to the VLM
    contact_sheet.png      all overlays tiled
    scene_3d.png           keypoints among the known meshes (perspective and top view)
    recording.rrd          a rerun recording, when the optional extra rerun-sdk is installed
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from zerodex.atomic import write_json_atomic, write_text_atomic
from zerodex.capture import Capture, save_png
from zerodex.contact_sheet import contact_sheet
from zerodex.grounding.grounder import GroundingResult, KeypointResult
from zerodex.grounding.overlays import draw_view_overlay, keypoint_colour
from zerodex.grounding.scene_picture import render_scene_picture
from zerodex.known_objects import KnownObject

GROUNDING_FORMAT = "zerodex-grounding"
GROUNDING_VERSION = 1


def grounding_to_dict(result: GroundingResult, vlm: dict[str, Any] | None = None, call_summary: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The JSON document of a grounding result (plain lists and numbers, no numpy)."""
    plan = result.plan
    return {
        "format": GROUNDING_FORMAT,
        "version": GROUNDING_VERSION,
        "instruction": result.instruction,
        "vlm": vlm or {},
        "views": list(result.views),
        "reference_view": result.reference_view,
        "reference_view_reason": plan.best_view_reason,
        "mode": result.mode,
        "recipe": plan.recipe,
        "roles": {
            role: None if getattr(plan, role) is None else getattr(plan, role).model_dump(mode="json")
            for role in ("tool", "target", "destination")
        },
        "view_descriptions": {d.view: d.description for d in plan.view_descriptions},
        "plan": [step.model_dump(mode="json") for step in plan.plan],
        "keypoints": [_keypoint_dict(k, result) for k in result.keypoints],
        "manipulated_object": result.manipulated_object,
        "affordance": _affordance_dict(result),
        "refinements": [_refinement_dict(r) for r in result.refinements],
        "rounds": [dict(r) for r in result.rounds],
        "vlm_calls": result.vlm_calls,
        "vlm_call_summary": call_summary or [],
        "failures": list(result.failures),
    }


def write_grounding_run(
    run_dir: str | Path,
    result: GroundingResult,
    capture: Capture,
    known_objects: Sequence[KnownObject] = (),
    vlm: dict[str, Any] | None = None,
    call_summary: list[dict[str, Any]] | None = None,
    extra: dict[str, Any] | None = None,
    remove_stale: bool = True,
) -> Path:
    """Write grounding.json and the pictures under `run_dir`; returns the grounding.json path.

    remove_stale: delete pictures an earlier run left that this one did not write (the commands
    pass False: their run folder removes only the files its marker lists, see `zerodex.run_folder`)."""
    root = Path(run_dir)
    doc = grounding_to_dict(result, vlm, call_summary)
    if extra:
        doc.update(extra)
    label = (vlm or {}).get("label", "")
    written: set[Path] = set()
    overlays = {}
    boxes = result.affordance.boxes_yx_1000 if result.affordance is not None else {}
    for view in result.views:
        kps = [(k.target.name, k.target.label, k.answers_yx_1000.get(view), _final_point(result, k), method_label(k)) for k in result.keypoints]
        title = f"{view}{' (reference)' if view == result.reference_view else ''} {label}".strip()
        overlays[view] = draw_view_overlay(capture.images[view], capture.rig[view], kps, boxes.get(view), title)
        written.add(save_png(root / "overlays" / f"{view}.png", overlays[view]))
    for kp_name, views in result.marked_views.items():
        for view, marked in views.items():
            written.add(save_png(root / "markers" / kp_name / f"{view}.png", marked.image))
    sheet = contact_sheet(overlays, max_width_px=1440, title=f"{result.instruction}  [{label}]" if label else result.instruction)
    save_png(root / "contact_sheet.png", sheet)
    if known_objects:
        pts = [(k.target.label.lower(), _final_point(result, k), keypoint_colour(k.target.label)) for k in result.keypoints if k.point_world is not None]
        region = result.affordance.region.points_world if result.affordance is not None and result.affordance.region is not None else None
        picture = render_scene_picture(known_objects, pts, region, title=result.instruction)
        written.add(save_png(root / "scene_3d.png", picture))
    if remove_stale:
        _remove_stale_pictures(root, written)
    lines = [f"instruction: {result.instruction}", f"reference view: {result.reference_view}", f"mode: {result.mode}"]
    lines += [f"round {r['round']}: {', '.join(r['queries'])}{' (fallback)' if r.get('fallback') else ''} ({r['calls']} calls, {r['wall_s']:.3f} s)"
              for r in result.rounds]
    lines += [f"keypoint {k.target.name}: {method_label(k)}" + (f" after: {'; '.join(k.fallback_trail)}" if k.fallback_trail else "")
              for k in result.keypoints]
    lines += [f"failure: {f}" for f in result.failures]
    from zerodex.grounding.recording import write_rerun_recording

    recording = write_rerun_recording(root / "recording.rrd", result, capture, known_objects)
    lines.append("rerun recording: " + ("recording.rrd" if recording else "not written (pip install rerun-sdk to get one)"))
    write_text_atomic(root / "log.txt", "\n".join(lines) + "\n")
    return write_json_atomic(root / "grounding.json", doc)


def _remove_stale_pictures(root: Path, written: set[Path]) -> None:
    """Delete pictures an earlier run left in `root` (overlays of views, marker images of keypoints,
    a 3D picture) that this run did not write, so the directory describes this run only."""
    stale = [p for folder in ("overlays", "markers") if (root / folder).is_dir() for p in (root / folder).rglob("*.png")]
    stale += [root / "scene_3d.png"] if (root / "scene_3d.png").is_file() else []
    for p in stale:
        if p not in written:
            p.unlink()
    markers = root / "markers"
    if markers.is_dir():
        for folder in sorted(markers.iterdir()):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()


def method_label(k: KeypointResult) -> str:
    """How a keypoint got its point, as the overlays and log.txt show it: the method, and for a
    fallback its name and confidence ('ray_voting, fallback stereo_partner_vote, conf 0.3')."""
    if k.fallback is None or k.point_world is None:
        return k.method
    return f"{k.method}, fallback {k.fallback}, conf {k.confidence:.1f}"


def _final_point(result: GroundingResult, k: KeypointResult) -> np.ndarray | None:
    return result.refined_point(k.target.name)


def _vec(v: Any) -> list[float] | None:
    return None if v is None else [float(x) for x in np.asarray(v, dtype=float).reshape(-1)]


def _keypoint_dict(k: KeypointResult, result: GroundingResult) -> dict[str, Any]:
    lift = k.lift
    votes = None
    if k.votes is not None:
        votes = {
            "winner_index": k.votes.winner_index,
            "depth_m": float(k.votes.depth_m),
            "decided_by": k.votes.decided_by,
            "tallies": [{"index": t.index, "votes": t.votes, "rank_weight": t.rank_weight, "views": list(t.views)} for t in k.votes.tallies],
            "rejected": [{"view": r.view, "index": r.index, "reason": r.reason} for r in k.votes.rejected],
        }
    return {
        "name": k.target.name,
        "label": k.target.label,
        "step_index": k.target.step_index,
        "description": k.target.description,
        "point_world": _vec(k.point_world),
        "refined_point_world": _vec(result.refined_point(k.target.name)),
        "method": k.method,
        "support": lift.support,
        "num_views": lift.num_views,
        "accepted_triangulation": k.accepted_triangulation,
        "support_views": list(lift.support_views),
        "outlier_views": list(lift.outlier_views),
        "null_views": list(lift.null_views),
        "reprojection_errors_px": {v: (float(e) if np.isfinite(e) else None) for v, e in lift.errors_px.items()},
        "triangulated_point_world": _vec(lift.point_world),
        "answers_yx_1000": {v: (None if a is None else [float(a[0]), float(a[1])]) for v, a in k.answers_yx_1000.items()},
        "ballots": [{"view": b.view, "ranked_indices": list(b.ranked_indices)} for b in k.ballots],
        "candidate_depths_m": None if k.candidates is None else [float(d) for d in k.candidates.depths_m],
        "votes": votes,
        "fallback": k.fallback,
        "confidence": float(k.confidence),
        "fallback_trail": list(k.fallback_trail),
        "fallback_ballots": [
            {"view": b.view, "ranked_indices": list(b.ranked_indices), "renumbered": b.view in k.renumbered_views} for b in k.fallback_ballots
        ],
        "failure": k.failure,
        "failure_reason": k.failure_reason,
        "free_point_world": _vec(k.point_world if k.free_point_world is None else k.free_point_world),
        "mesh_aware": _mesh_aware_dict(k),
    }


def _mesh_aware_dict(k: KeypointResult) -> dict[str, Any] | None:
    """The mesh-aware outcome of a keypoint (None where it was not tried: off, another label, no point)."""
    m = k.mesh_aware
    if m is None:
        return None
    return {
        "used": bool(m.applied),
        "object": m.object_name,
        "reason": m.reason,
        "shift_m": None if m.shift_m is None else float(m.shift_m),
        "views_explained_free": int(m.views_explained_free),
        "views_explained": int(m.views_explained),
    }


def _affordance_dict(result: GroundingResult) -> dict[str, Any] | None:
    a = result.affordance
    if a is None:
        return None
    region = None
    if a.region is not None:
        region = {
            "vertex_count": int(len(a.region.vertex_indices)),
            "centroid_world": _vec(a.region.centroid_world),
            "views_used": list(a.region.views_used),
            "tau": a.region.tau,
            "vertex_indices": [int(i) for i in a.region.vertex_indices],
            **_region_samples_dict(a.region),
        }
    return {
        "mode": a.mode,
        "object": a.object_name,
        "boxes_yx_1000": {v: (None if b is None else [float(x) for x in b]) for v, b in a.boxes_yx_1000.items()},
        "region": region,
        "failure": a.failure,
    }


def _region_samples_dict(region: Any) -> dict[str, Any]:
    """The region's surface points with outward normals (affordance.AffordanceRegion's samples), world
    and object frame, rounded to the micrometre: what `zerodex grasp generate --grounding` reads."""
    def rows(a: Any) -> list[list[float]] | None:
        return None if a is None else np.round(np.asarray(a, dtype=np.float64), 6).tolist()

    return {
        "sampling": region.sampling,
        "sample_count": 0 if region.samples_world is None else int(len(region.samples_world)),
        "points_world": rows(region.samples_world),
        "normals_world": rows(region.sample_normals_world),
        "points_obj": rows(region.samples_obj),
        "normals_obj": rows(region.sample_normals_obj),
    }


def _refinement_dict(r: Any) -> dict[str, Any]:
    ref = r.refinement
    return {
        "keypoint": r.keypoint,
        "kind": r.kind,
        "candidate_world": None if ref is None else _vec(ref.candidate_world),
        "point_world": None if ref is None else _vec(ref.point_world),
        "move_m": None if ref is None else _vec(ref.move_m),
        "penetration_before_m": None if ref is None else float(ref.penetration_before_m),
        "penetration_after_m": None if ref is None else float(ref.penetration_after_m),
        "positions_tested": None if ref is None else int(ref.positions_tested),
        "failure": r.failure,
    }
