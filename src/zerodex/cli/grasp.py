"""`zerodex grasp generate`: template grasps for the RH56 on a library object's ground-truth grasp part.

A benchmark and debugging aid: the region is the library's own part label (not grounded), and every
output says so. Writes `grasps.json` (docs/grasp.md), a contact sheet of the best grasps from two
angles with the region shown, and `grasp.log`; prints a table and the run folder last.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from zerodex.cli.common import console, err_console, fail, print_json, run_dir_option

app = typer.Typer(help="Dexterous grasps for the Inspire RH56: generate and validate.", no_args_is_help=True)

GRASPS_FILE = "grasps.json"
CONTACT_SHEET_FILE = "contact_sheet.png"
LOG_FILE = "grasp.log"
GRASPS_FORMAT = "zerodex-grasps"
#: Camera angles (azimuth, elevation in degrees) of the two views of each grasp in the sheet.
SHEET_VIEWS = ((30.0, -20.0), (210.0, -20.0))


@app.command("generate")
def generate_cmd(
    category: str = typer.Option(..., "--category", help="Library category (its ground-truth grasp part is the region)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Object parameter seed (0 or more)."),
    num: int = typer.Option(8, "--num", min=1, help="Candidates validated in physics, best first (and shown in the sheet, at most 4)."),
    method: str = typer.Option("template", "--method", help="template (the only method built so far)."),
    out: str | None = typer.Option(None, "--out", help="Run directory (default runs/grasp-<category>-<seed>)."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty folder another command wrote."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Sample template grasps on a library object's grasp part, validate the best in MuJoCo physics,
    write grasps.json, a contact sheet and a log."""
    from zerodex.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic
    from zerodex.bench.grasp_objects import graspable_categories, library_grasp_problem
    from zerodex.errors import ZeroDexError
    from zerodex.grasp import GraspScene, TemplateSettings, sample_template_grasps
    from zerodex.run_folder import RunFolder

    if method != "template":
        fail(f"--method {method!r}: only 'template' is built so far")
    if category not in graspable_categories():
        fail(f"unknown category {category!r}; known: {', '.join(graspable_categories())}")
    folder = run_dir_option(out, Path("runs") / f"grasp-{category}-{seed}")
    t0 = time.perf_counter()
    log: list[str] = []
    try:
        with err_console.status(f"building {category} seed {seed} and the hand"):
            problem = library_grasp_problem(category, seed)
            scene = GraspScene(problem.object)
        log.append(f"object {category} seed {seed}: {len(problem.object.pieces_obj)} pieces, estimated mass "
                   f"{scene.mass_kg:.3f} kg at {problem.object.density_kg_m3:g} kg/m^3 (library's true mass "
                   f"{problem.true_mass_kg:.3f} kg)")
        log.append(f"region: {problem.region_label}, {len(problem.region_points_obj)} area-weighted samples")
        settings = TemplateSettings(max_validations=num, seed=seed)
        with err_console.status(f"sampling template grasps and validating the best {num}"):
            result = sample_template_grasps(scene, problem.region_points_obj, problem.region_normals_obj, settings)
    except ZeroDexError as exc:
        fail(str(exc))
    fit = result.fit
    log.append(f"cylinder fit: radius {fit.radius_m * 1000:.1f} mm, extent {fit.extent_m * 1000:.1f} mm, residual "
               f"{fit.residual_m * 1000:.2f} mm, quality {fit.quality:.2f}, handle-like {fit.handle_like}")
    log.append(f"poses tried {result.poses_tried}, dropped at the pregrasp {result.pregrasp_rejected}, closed "
               f"{len(result.grasps)} in {result.generate_s:.2f} s; validated {min(num, len(result.grasps))} in {result.validate_s:.2f} s")
    validated = [g for g in result.grasps if g.validation is not None]
    for i, g in enumerate(validated):
        v = g.validation
        log.append(f"#{i} {g.label} score {g.score:.2f}: {'PASS' if v.passed else v.reason} "
                   f"({v.sim_steps} steps, {v.wall_s:.2f} s)")
    summary = {
        "format": GRASPS_FORMAT,
        "version": 1,
        "category": category,
        "seed": seed,
        "object": problem.object.name,
        "method": method,
        "region": {"source": "ground_truth", "label": problem.region_label, "points": len(problem.region_points_obj)},
        "mass_kg": {"estimated": scene.mass_kg, "density_kg_m3": problem.object.density_kg_m3, "library_true": problem.true_mass_kg},
        "fit": {"radius_m": fit.radius_m, "extent_m": fit.extent_m, "residual_m": fit.residual_m, "quality": fit.quality,
                "handle_like": fit.handle_like, "axis_obj": fit.axis_obj.tolist(), "centre_obj": fit.centre_obj.tolist()},
        "counts": {"poses_tried": result.poses_tried, "pregrasp_rejected": result.pregrasp_rejected,
                   "closed": len(result.grasps), "validated": len(validated),
                   "passed": sum(g.validated for g in validated)},
        "times_s": {"generate": result.generate_s, "validate": result.validate_s, "wall": None},
    }
    try:
        with RunFolder.open(folder, "grasp generate", force=force):
            doc = dict(summary, grasps=[g.to_json() for g in result.grasps])
            write_json_atomic(folder / GRASPS_FILE, doc)
            shown = sorted(validated, key=lambda g: not g.validated)[:4]
            if shown:
                sheet = _contact_sheet(problem, shown, f"{category} seed {seed}: template grasps ({problem.region_label} in green)")
                write_bytes_atomic(folder / CONTACT_SHEET_FILE, _png(sheet))
            write_text_atomic(folder / LOG_FILE, "\n".join(log) + "\n")
    except ZeroDexError as exc:
        fail(str(exc))
    summary["times_s"]["wall"] = time.perf_counter() - t0
    summary["run_dir"] = str(folder)
    summary["best"] = [{"label": g.label, "score": g.score, "passed": g.validated,
                        "reason": g.validation.reason} for g in validated]
    if json_out:
        print_json(summary)
        return
    _print_table(summary)
    console.print(str(folder), highlight=False, markup=False)


def _print_table(summary: dict) -> None:
    from rich.table import Table

    table = Table(title=f"grasp generate: {summary['category']} seed {summary['seed']} "
                        f"(region: {summary['region']['label']})")
    for col in ("#", "grasp", "score", "validation"):
        table.add_column(col)
    for i, g in enumerate(summary["best"]):
        table.add_row(str(i), g["label"], f"{g['score']:.2f}", "[green]pass[/]" if g["passed"] else (g["reason"] or ""))
    console.print(table)
    c = summary["counts"]
    console.print(f"{c['passed']} of {c['validated']} validated grasps hold; {c['closed']} closed of {c['poses_tried']} "
                  f"poses ({summary['times_s']['generate']:.1f} s generate, {summary['times_s']['validate']:.1f} s validate)",
                  markup=False, highlight=False)


def _contact_sheet(problem, grasps, title: str):
    """Each grasp from the two `SHEET_VIEWS`, in a scene with the hand's visual meshes."""
    import numpy as np

    from zerodex.contact_sheet import contact_sheet
    from zerodex.grasp import GraspScene
    from zerodex.grasp.render import render_grasp

    scene = GraspScene(problem.object, visual=True)
    images: dict[str, np.ndarray] = {}
    for i, g in enumerate(grasps):
        verdict = "pass" if g.validated else "fail"
        for az, el in SHEET_VIEWS:
            images[f"#{i} {g.label} {verdict} (az {az:.0f})"] = render_grasp(
                scene, g, az, el, width=400, height=300, region_points_obj=problem.region_points_obj)
    return contact_sheet(images, columns=2, title=title)


def _png(image) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()
