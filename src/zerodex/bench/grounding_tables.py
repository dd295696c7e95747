"""The grounding benchmark's output: rows per method x views x refine (all scenarios and each), the
affordance rows, the JSON object, and the rich tables, footer and summary line.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zerodex.bench.grounding_runner import AFFORDANCE_MODES, BENCH_MAX_CONCURRENCY, METHODS, GroundingBenchReport
from zerodex.bench.grounding_scoring import GROSS_ERROR_M, Sample
from zerodex.bench.mesh_aware_study import FLOOR_DRAWS, PRIORS, LabelSample, default_config
from zerodex.bench.metrics import cm, collision_free, fraction, mean_or_none, median_or_none

# ---------------------------------------------------------------------------- aggregation
ROW_KEYS = (
    "method", "views", "refine", "scenario", "L_grasp_cm_mean", "L_grasp_cm_median", "L_apply_cm_mean",
    "L_place_cm_mean", "phi_m_mm_mean", "collision_free_frac", "triangulation_accepted_frac",
    "vlm_calls_per_subtask", "wall_s_per_subtask", "sequential_s_per_subtask", "keypoint_failure_frac", "gross_error_frac",
)
#: Goals of issue 8 at 3 views, all scenarios (means over the seeds).
GOAL_L_GRASP_CM = 2.0
GOAL_L_APPLY_CM = 1.0
GOAL_FLOOR_FACTOR = 1.25
GOAL_STEREO_FRACTION = 1.0 / 3.0
GOAL_SCENARIO = "cluttered_precise_pick_place"



def _row(samples: list[Sample], scenario: str) -> tuple[dict[str, Any], dict[str, Any]]:
    s0 = samples[0]
    pens = [s.penetration_m for s in samples if s.penetration_m is not None]
    kps = sum(s.keypoints for s in samples)
    walls = [s.wall_1s for s in samples if s.wall_1s is not None]
    scored = sum(s.keypoints_scored for s in samples)
    row = {
        "method": s0.method,
        "views": s0.views,
        "refine": s0.refine,
        "scenario": scenario,
        "L_grasp_cm_mean": cm(mean_or_none(s.grasp_err_m for s in samples)),
        "L_grasp_cm_median": cm(median_or_none(s.grasp_err_m for s in samples)),
        "L_apply_cm_mean": cm(mean_or_none(s.apply_err_m for s in samples if s.mode == "tool")),
        "L_place_cm_mean": cm(mean_or_none(s.place_err_m for s in samples if s.mode == "pick")),
        "phi_m_mm_mean": None if not pens else 1000.0 * float(np.mean(pens)),
        "collision_free_frac": fraction(collision_free(p) for p in pens),
        "triangulation_accepted_frac": (sum(s.triangulated for s in samples) / kps) if kps else 0.0,
        "vlm_calls_per_subtask": float(np.mean([s.vlm_calls for s in samples])),
        "wall_s_per_subtask": float(np.mean(walls)) if walls else None,
        "sequential_s_per_subtask": float(np.mean([s.vlm_calls for s in samples])) * 1.0,
        "keypoint_failure_frac": (sum(s.keypoints_failed for s in samples) / scored) if scored else None,
        "gross_error_frac": (sum(s.keypoints_gross for s in samples) / scored) if scored else None,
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
        "keypoints_scored": scored,
        "mesh_aware_applied_frac": (sum(s.mesh_applied for s in samples) / kps) if kps else 0.0,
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
        for mode in report.affordance_modes or AFFORDANCE_MODES:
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
                    "centroid_to_grasp_part_cm_mean": cm(mean_or_none(a.centroid_err_m for a in group)),
                    "centroid_to_grasp_part_cm_median": cm(median_or_none(a.centroid_err_m for a in group)),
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
                "by_label": floor_rows(report),
                "by_label_rule": ("per episode, the truth target's exact projection + the same noise in every view whose image holds it, "
                                  f"{FLOOR_DRAWS} draws; free = the robust lift where accepted, mesh_aware = that lift re-estimated by the default rule"),
            },
            "mesh_aware": {
                "rule": mesh_rule_dict(),
                "by_label": label_rows(report),
                "goals": goal_rows(report),
            },
            "setup": setup_dict(report),
            "machine": machine,
        }
    )


def mesh_rule_dict() -> dict[str, Any]:
    cfg = default_config()
    return {"labels": list(cfg.labels), "priors": {label: cfg.prior_of(label) for label in cfg.labels},
            "movable_only_labels": [label for label in cfg.labels if cfg.movable_only(label)], "max_free_distance_m": cfg.max_free_distance_m, "max_shift_m": cfg.max_shift_m,
            "epsilon_px_at_640x480": cfg.epsilon_px, "sigma_px_at_640x480": "the profile's pointing noise"}


def _label_groups(samples: list[LabelSample], kind: str, by_scenario: bool) -> dict[tuple, list[LabelSample]]:
    groups: dict[tuple, list[LabelSample]] = {}
    for s in samples:
        if s.kind != kind:
            continue
        key = (s.views, s.label, s.target, s.scenario if by_scenario else "all")
        groups.setdefault(key, []).append(s)
    return dict(sorted(groups.items()))


def label_rows(report: GroundingBenchReport) -> list[dict[str, Any]]:
    """Per views x label x target (all scenarios, then each): the free error and each prior's error,
    on the ours run's answers (same answers, paired), and the default rule's error."""
    out = []
    for by_scenario in (False, True):
        for (views, label, target, scenario), group in _label_groups(report.label_samples, "answers", by_scenario).items():
            row: dict[str, Any] = {"views": views, "label": label, "target": target, "scenario": scenario, "keypoints": len(group),
                                   "free_cm_mean": cm(mean_or_none(s.free_err_m for s in group))}
            for prior in PRIORS:
                row[f"{prior}_cm_mean"] = cm(mean_or_none(s.err_m.get(prior) for s in group))
                row[f"{prior}_applied_frac"] = fraction(s.applied.get(prior, False) for s in group)
            row["default_cm_mean"] = cm(mean_or_none(s.default_err_m for s in group))
            out.append(row)
    return out


def floor_rows(report: GroundingBenchReport) -> list[dict[str, Any]]:
    """The noise floor per views x label x target over all scenarios: free and mesh-aware (default rule)."""
    out = []
    for (views, label, target, _), group in _label_groups(report.label_samples, "floor", False).items():
        row: dict[str, Any] = {"views": views, "label": label, "target": target, "draws": len(group),
                               "free_cm_mean": cm(mean_or_none(s.free_err_m for s in group)),
                               "mesh_aware_cm_mean": cm(mean_or_none(s.default_err_m for s in group))}
        for prior in PRIORS:
            row[f"{prior}_cm_mean"] = cm(mean_or_none(s.err_m.get(prior) for s in group))
        out.append(row)
    return out


def goal_rows(report: GroundingBenchReport) -> list[dict[str, Any]]:
    """Issue 8's goals at 3 views for ours_mesh_aware (refined rows), each with its value and bound."""
    if 3 not in report.views:
        return []
    rows, _ = report_rows(report)

    def get(method: str, key: str, scenario: str = "all", refine: bool = True, views: int = 3) -> float | None:
        r = next((r for r in rows if r["method"] == method and r["views"] == views and r["refine"] == refine and r["scenario"] == scenario), None)
        return None if r is None else r[key]

    goals = [
        ("L_grasp_cm_mean", get("ours_mesh_aware", "L_grasp_cm_mean"), GOAL_L_GRASP_CM),
        ("L_apply_cm_mean", get("ours_mesh_aware", "L_apply_cm_mean"), GOAL_L_APPLY_CM),
    ]
    stereo = get("rgbd_stereo", "L_grasp_cm_mean", GOAL_SCENARIO, refine=False, views=1)
    goals.append((f"L_grasp_cm_mean on {GOAL_SCENARIO} (a third of rgbd_stereo)", get("ours_mesh_aware", "L_grasp_cm_mean", GOAL_SCENARIO),
                  None if stereo is None else stereo * GOAL_STEREO_FRACTION))
    answers = {(r["label"], r["target"]): r for r in label_rows(report) if r["views"] == 3 and r["scenario"] == "all"}
    for f in floor_rows(report):
        if f["views"] != 3 or (f["label"], f["target"]) not in answers or f["mesh_aware_cm_mean"] is None:
            continue
        goals.append((f"{f['label']} ({f['target']}) within {GOAL_FLOOR_FACTOR:g} x mesh-aware floor",
                      answers[(f["label"], f["target"])]["default_cm_mean"], GOAL_FLOOR_FACTOR * f["mesh_aware_cm_mean"]))
    return [{"goal": g, "value_cm": v, "bound_cm": b, "met": None if v is None or b is None else bool(v <= b)} for g, v, b in goals]


def setup_dict(report: GroundingBenchReport) -> dict[str, Any]:
    last = report.first_seed + report.episodes - 1
    return {
        "scenarios": list(report.scenarios),
        "seeds": f"{report.first_seed}..{last} per scenario (scene and simulated-VLM seed)",
        "view_sets": {str(n): list(v) for n, v in report.view_sets.items()},
        "baseline_view": report.stereo_view,
        "latency_used_s": report.latency_s,
        "timed_episodes_per_scenario": min(report.timed_episodes, report.episodes),
        "wall_time_rule": "wall at 1 s/call = waiting / latency_used + (wall - waiting), waiting = time with calls in flight, measured in the timed run",
        "max_concurrency": BENCH_MAX_CONCURRENCY,
        "default_affordance": report.default_affordance,
        "affordance_variants": list(report.affordance_modes),
        "jobs": report.jobs,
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
                "triang.", "fail", "kp fail", "gross", "calls", "wall s", "seq. s"):
        t.add_column(col, justify="left" if col == "method" else "right", no_wrap=col == "method")
    for row, d in zip(rows, details):
        if row["scenario"] != "all":
            continue
        t.add_row(
            row["method"], str(row["views"]), "yes" if row["refine"] else "no",
            _f(row["L_grasp_cm_mean"]), _f(row["L_grasp_cm_median"]), _f(row["L_apply_cm_mean"]), _f(row["L_place_cm_mean"]),
            _f(row["phi_m_mm_mean"], "{:.1f}"), _f(row["collision_free_frac"], "{:.0%}"),
            _f(row["triangulation_accepted_frac"], "{:.0%}") if row["method"].startswith("ours") else "-",
            f"{d['grasp_failures']}/{d['apply_failures'] + d['place_failures']}",
            _f(row["keypoint_failure_frac"], "{:.1%}"), _f(row["gross_error_frac"], "{:.1%}"),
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
        t.add_column(f"{m} {v}v" if m.startswith("ours") else m, justify="right")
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


def mesh_aware_table(report: GroundingBenchReport):
    """Per label and target: free vs mesh-aware errors on the same answers, with the floors."""
    from rich.table import Table

    floors = {(f["views"], f["label"], f["target"]): f for f in floor_rows(report)}
    t = Table(title="Mesh-aware keypoints per label (same answers as ours; mean cm; floor: exact projections + noise)")
    for col in ("views", "label", "target", "n", "free", "solid", "applied", "surface", "applied", "default rule", "floor free", "floor mesh"):
        t.add_column(col, justify="left" if col in ("label", "target") else "right", no_wrap=True)
    for r in label_rows(report):
        if r["scenario"] != "all":
            continue
        f = floors.get((r["views"], r["label"], r["target"]), {})
        t.add_row(
            str(r["views"]), r["label"], r["target"], str(r["keypoints"]), _f(r["free_cm_mean"]),
            _f(r["solid_cm_mean"]), _f(r["solid_applied_frac"], "{:.0%}"), _f(r["surface_cm_mean"]), _f(r["surface_applied_frac"], "{:.0%}"),
            _f(r["default_cm_mean"]), _f(f.get("free_cm_mean")), _f(f.get("mesh_aware_cm_mean")),
        )
    return t


def goals_table(report: GroundingBenchReport):
    from rich.table import Table

    t = Table(title="Goals of issue 8 (ours_mesh_aware, 3 views, all scenarios, refined rows)")
    for col in ("goal", "value cm", "bound cm", "met"):
        t.add_column(col, justify="left" if col == "goal" else "right")
    for g in goal_rows(report):
        t.add_row(g["goal"], _f(g["value_cm"]), _f(g["bound_cm"]), "-" if g["met"] is None else ("yes" if g["met"] else "no"))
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
        (f"kp fail: keypoints with no point or more than {GROSS_ERROR_M * 100:g} cm from their target; gross: with a point more than "
         f"{GROSS_ERROR_M * 100:g} cm off, whatever the method. ours_mesh_aware: the default Grounder, keypoints re-estimated on the known "
         f"objects' meshes and poses ({_rule_text()}), on the same answers as ours (mesh-aware off)."),
        ("fail: episodes whose grasp / apply-or-place point failed (no lift, or no valid depth), excluded from the means; phi_m and "
         "coll.-free: the manipulated object at the placement (WAYPOINT before RELEASE, pick tasks), collision free at <= 1 mm; "
         "refine=no rows score the lifted points of the same runs."),
    ]


def _rule_text() -> str:
    cfg = default_config()
    return ", ".join(f"{label} {cfg.prior_of(label)} prior" + (" (movable objects)" if cfg.movable_only(label) else "") for label in cfg.labels)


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
