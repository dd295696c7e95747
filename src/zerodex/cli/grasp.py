"""`zerodex grasp generate` and `zerodex grasp export`: grasps for the RH56 on an affordance region.

`generate --capture DIR --grounding runs/NAME/grounding.json`: the grounded object (a known object
of the capture) and the region voted by `zerodex ground`; `generate --category C --seed S`: a library
object with its ground-truth grasp part as the region (a benchmark and debugging aid, labelled so in
every output). Either writes `grasps.json` (docs/grasp.md), the object's convex pieces, a contact
sheet of the best grasps from two angles with the region shown, and `grasp.log`; prints a table and
the run folder last. `export --format dexgraspbench OUT` writes the grasps in DexGraspBench's layout.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import typer

from zerodex.cli.common import console, err_console, fail, print_json, run_dir_option

app = typer.Typer(help="Dexterous grasps for the Inspire RH56: generate, validate and export.", no_args_is_help=True)

GRASPS_FILE = "grasps.json"
CONTACT_SHEET_FILE = "contact_sheet.png"
LOG_FILE = "grasp.log"
GRASPS_FORMAT = "zerodex-grasps"
GRASPS_VERSION = 2
#: Camera angles (azimuth, elevation in degrees) of the two views of each grasp in the sheet.
SHEET_VIEWS = ((30.0, -20.0), (210.0, -20.0))
GROUNDED_REGION_LABEL = "grounded affordance region (zerodex ground)"


@dataclass(eq=False)
class GraspInput:
    """What `generate` grasps: the object, the region (object frame), where both came from."""

    object: Any  # zerodex.grasp.GraspObject
    region_points_obj: np.ndarray
    region_normals_obj: np.ndarray
    region_source: str  # "ground_truth" | "grounded"
    region_label: str
    title: str
    record: dict[str, Any] = field(default_factory=dict)
    true_mass_kg: float | None = None
    T_world_obj: np.ndarray | None = None
    obstacles_world: dict[str, Any] = field(default_factory=dict)  # name -> trimesh.Trimesh in the world


@app.command("generate")
def generate_cmd(
    capture: str | None = typer.Option(None, "--capture", help="Capture folder (its objects/objects.json holds the known objects)."),
    grounding: str | None = typer.Option(None, "--grounding", help="grounding.json of `zerodex ground` on that capture (the affordance region)."),
    category: str | None = typer.Option(None, "--category", help="Instead: a library category, its ground-truth grasp part as the region."),
    seed: int = typer.Option(0, "--seed", min=0, help="Library object parameter seed, and the generator's seed (0 or more)."),
    num: int = typer.Option(8, "--num", min=1, help="Candidates validated in physics, best first (the sheet shows at most 4)."),
    method: str = typer.Option("auto", "--method", help="template, optimize, or auto (the region's cylinder fit decides)."),
    no_affordance: bool = typer.Option(False, "--no-affordance", help="Optimizer without L_aff (the ablation)."),
    out: str | None = typer.Option(None, "--out", help="Run directory (default runs/grasp-<object>-<seed>)."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty folder another command wrote."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Generate grasps on the affordance region, validate the best in MuJoCo physics, write grasps.json,
    a contact sheet and a log."""
    from zerodex.errors import ZeroDexError
    from zerodex.grasp.generate import METHODS

    if method not in METHODS:
        fail(f"--method {method!r}: expected one of {', '.join(METHODS)}")
    library = category is not None
    if library == (capture is not None or grounding is not None):
        fail("give either --capture DIR --grounding FILE or --category C (library ground truth)")
    if not library and (capture is None or grounding is None):
        fail("--capture and --grounding go together")
    t0 = time.perf_counter()
    try:
        if library:
            from zerodex.bench.grasp_objects import graspable_categories

            if category not in graspable_categories():
                fail(f"unknown category {category!r}; known: {', '.join(graspable_categories())}")
            folder = run_dir_option(out, Path("runs") / f"grasp-{category}-{seed}")
            with err_console.status(f"building {category} seed {seed}"):
                inp = library_input(category, seed)
        else:
            inp = grounded_input(Path(capture), Path(grounding))
            folder = run_dir_option(out, Path("runs") / f"grasp-{inp.object.name}-{seed}")
        with err_console.status(f"generating ({method}) and validating the best {num}"):
            summary = run_generate(inp, folder, method, num, seed, not no_affordance, force)
    except ZeroDexError as exc:
        fail(str(exc))
    summary["times_s"]["wall"] = time.perf_counter() - t0
    if json_out:
        print_json(summary)
        return
    _print_table(summary)
    console.print(str(folder), highlight=False, markup=False)


@app.command("export")
def export_cmd(
    out: str = typer.Argument(..., help="Output folder of the export."),
    grasps: str | None = typer.Option(None, "--grasps", help="grasps.json (default: the newest runs/*/grasps.json)."),
    fmt: str = typer.Option("dexgraspbench", "--format", help="dexgraspbench (the only format)."),
    which: str = typer.Option("validated", "--which", help="validated (default), passed, or all candidates."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a line."),
) -> None:
    """Write grasps in DexGraspBench's layout (objects/<code>/..., graspdata/<code>/scale100_pose000/<i>.npy)."""
    from zerodex.errors import ZeroDexError
    from zerodex.grasp.export import DEXGRASPBENCH, export_dexgraspbench

    if fmt != DEXGRASPBENCH:
        fail(f"--format {fmt!r}: only '{DEXGRASPBENCH}' is supported")
    if not out.strip():
        fail("OUT: an empty path; name the export folder")
    path = Path(grasps) if grasps is not None else newest_grasps()
    if not path.is_file():
        fail(f"--grasps {path}: no such file")
    try:
        summary = export_dexgraspbench(path, Path(out), which)
    except ZeroDexError as exc:
        fail(str(exc))
    doc = {"grasps_json": str(path), "out": str(out), "format": fmt, "object_code": summary.code,
           "object_dir": str(summary.object_dir), "pieces": summary.pieces, "grasps": len(summary.grasp_files)}
    if json_out:
        print_json(doc)
        return
    console.print(f"{len(summary.grasp_files)} grasps of '{summary.code}' ({summary.pieces} convex pieces) from {path}",
                  highlight=False, markup=False)
    console.print(str(out), highlight=False, markup=False)


def newest_grasps(runs: Path = Path("runs")) -> Path:
    """The most recently written runs/*/grasps.json (an error when there is none)."""
    found = sorted(runs.glob(f"*/{GRASPS_FILE}"), key=lambda p: p.stat().st_mtime) if runs.is_dir() else []
    if not found:
        fail(f"no {runs}/*/{GRASPS_FILE}: run `zerodex grasp generate` first or give --grasps")
    return found[-1]


# --------------------------------------------------------------------------- inputs
def library_input(category: str, seed: int) -> GraspInput:
    """A library object with its ground-truth grasp part as the region (labelled as such)."""
    from zerodex.bench.grasp_objects import library_grasp_problem

    problem = library_grasp_problem(category, seed)
    return GraspInput(problem.object, problem.region_points_obj, problem.region_normals_obj, "ground_truth",
                      problem.region_label, f"{category} seed {seed}", {"category": category, "seed": seed},
                      true_mass_kg=problem.true_mass_kg)


def grounded_input(capture_dir: Path, grounding_json: Path) -> GraspInput:
    """The grounded object (a known object of the capture) and the region `zerodex ground` voted on it."""
    from zerodex.errors import ZeroDexError
    from zerodex.execution.grasp_input import grasp_object_from_known
    from zerodex.grasp.region import dense_region_samples
    from zerodex.known_objects import load_known_objects

    if not capture_dir.is_dir():
        raise ZeroDexError(f"--capture {capture_dir}: no such folder")
    known = load_known_objects(capture_dir)
    if not known:
        raise ZeroDexError(f"--capture {capture_dir}: no known objects (objects/objects.json)")
    try:
        doc = json.loads(grounding_json.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ZeroDexError(f"--grounding {grounding_json}: cannot read: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != "zerodex-grounding":
        raise ZeroDexError(f"--grounding {grounding_json}: not a zerodex-grounding document")
    aff = doc.get("affordance") or {}
    region = aff.get("region")
    if not region:
        raise ZeroDexError(f"--grounding {grounding_json}: no affordance region ({aff.get('failure') or 'affordance off'})")
    name = aff.get("object")
    by_name = {o.name: o for o in known}
    if name not in by_name:
        raise ZeroDexError(f"--grounding {grounding_json}: its object {name!r} is not among the capture's known "
                           f"objects ({', '.join(by_name)})")
    target = by_name[name]
    if region.get("points_obj") and region.get("normals_obj"):
        p = np.asarray(region["points_obj"], dtype=np.float64)
        n = np.asarray(region["normals_obj"], dtype=np.float64)
        sampling = region.get("sampling", "dense")
    else:  # a grounding.json from before the dense vote: sample the faces of its vertices
        p, n = dense_region_samples(target.mesh_obj, np.asarray(region.get("vertex_indices", []), dtype=np.int64))
        sampling = "vertices, faces sampled here"
    if p.ndim != 2 or p.shape[1] != 3 or p.shape != n.shape or len(p) < 6:
        raise ZeroDexError(f"--grounding {grounding_json}: the region has {len(p)} points; at least 6 with normals needed")
    obstacles = {o.name: o.mesh_world() for o in known if o.name != target.name}
    vlm = doc.get("vlm", {}) or {}
    label = f"{GROUNDED_REGION_LABEL}, VLM: {vlm.get('label') or vlm.get('backend') or 'unknown'}"
    if vlm.get("simulated") and "simulated VLM" not in label:
        label += " (simulated VLM)"
    return GraspInput(grasp_object_from_known(target), p, n, "grounded", label, f"{target.name} ({target.category})",
                      {"capture": str(capture_dir), "grounding": str(grounding_json), "known_object": target.name,
                       "category": target.category, "region_sampling": sampling, "vlm": vlm,
                       "instruction": doc.get("instruction")},
                      T_world_obj=target.T_world_obj, obstacles_world=obstacles)


# --------------------------------------------------------------------------- the run
def run_generate(inp: GraspInput, folder: Path, method: str, num: int, seed: int, use_affordance: bool,
                 force: bool = False) -> dict[str, Any]:
    """Generate, validate, and write the run folder; returns the summary (the --json object)."""
    from zerodex.atomic import write_json_atomic, write_text_atomic
    from zerodex.capture import save_png
    from zerodex.grasp import GraspScene
    from zerodex.grasp.export import PIECES_DIR, write_object_pieces
    from zerodex.grasp.generate import generate_grasps
    from zerodex.run_folder import RunFolder

    log: list[str] = []
    scene = GraspScene(inp.object)
    log.append(f"object {inp.title}: {len(inp.object.pieces_obj)} convex pieces, estimated mass {scene.mass_kg:.3f} kg at "
               f"{inp.object.density_kg_m3:g} kg/m^3" + (f" (library's true mass {inp.true_mass_kg:.3f} kg)" if inp.true_mass_kg else ""))
    log.append(f"region: {inp.region_label}, {len(inp.region_points_obj)} points with normals")
    if inp.obstacles_world:
        log.append(f"obstacles: {', '.join(inp.obstacles_world)} are not in the grasp scene (GraspScene holds the hand "
                   "and one object); each validated grasp's clearance to them is measured after the fact")
    result = generate_grasps(scene, inp.region_points_obj, inp.region_normals_obj, method=method, num_validate=num,
                             seed=seed, use_affordance=use_affordance)
    fit = result.fit
    if fit is not None:
        log.append(f"cylinder fit: radius {fit.radius_m * 1000:.1f} mm, extent {fit.extent_m * 1000:.1f} mm, residual "
                   f"{fit.residual_m * 1000:.2f} mm, quality {fit.quality:.2f}, handle-like {fit.handle_like}")
    validated = [g for g in result.grasps if g.validation is not None]
    log.append(f"method {method} -> {result.method_used}: {result.candidates} candidates in {result.generate_s:.2f} s; "
               f"validated {len(validated)} in {result.validate_s:.2f} s")
    clearances = _obstacle_clearances(inp, validated)
    for i, g in enumerate(validated):
        v = g.validation
        extra = ""
        if clearances:
            near = min(clearances[i], key=clearances[i].get)
            extra = f", nearest obstacle {near} {clearances[i][near] * 1000:.1f} mm"
        log.append(f"#{i} {g.label} score {g.score:.2f}: {'PASS' if v.passed else v.reason} ({v.sim_steps} steps, {v.wall_s:.2f} s{extra})")
    summary: dict[str, Any] = {
        "format": GRASPS_FORMAT,
        "version": GRASPS_VERSION,
        **inp.record,
        "object": inp.object.name,
        "method": method,
        "method_used": result.method_used,
        "use_affordance": use_affordance,
        "region": {"source": inp.region_source, "label": inp.region_label, "points": len(inp.region_points_obj)},
        "mass_kg": {"estimated": scene.mass_kg, "density_kg_m3": inp.object.density_kg_m3, "library_true": inp.true_mass_kg},
        "fit": None if fit is None else {
            "radius_m": fit.radius_m, "extent_m": fit.extent_m, "residual_m": fit.residual_m, "quality": fit.quality,
            "handle_like": fit.handle_like, "axis_obj": fit.axis_obj.tolist(), "centre_obj": fit.centre_obj.tolist()},
        "obstacles": sorted(inp.obstacles_world),
        "counts": {"candidates": result.candidates, "validated": len(validated), "passed": sum(g.validated for g in validated)},
        "times_s": {"generate": result.generate_s, "validate": result.validate_s, "wall": None},
    }
    with RunFolder.open(folder, "grasp generate", force=force):
        pieces = write_object_pieces(inp.object.hulls_obj, folder / PIECES_DIR)
        grasps_doc = []
        for g in result.grasps:
            entry = g.to_json()
            if g.validation is not None and clearances:
                entry["obstacle_clearance_m"] = clearances[validated.index(g)]  # per obstacle
            grasps_doc.append(entry)
        doc = dict(summary,
                   region=dict(summary["region"], points_obj=np.round(inp.region_points_obj, 6).tolist(),
                               normals_obj=np.round(inp.region_normals_obj, 6).tolist()),
                   object_pieces={"dir": PIECES_DIR, "files": pieces, "density_kg_m3": inp.object.density_kg_m3},
                   T_world_obj=None if inp.T_world_obj is None else np.asarray(inp.T_world_obj).tolist(),
                   grasps=grasps_doc)
        write_json_atomic(folder / GRASPS_FILE, doc)
        shown = sorted(validated, key=lambda g: not g.validated)[:4]
        if shown:
            sheet = _contact_sheet(inp, shown, f"{inp.title}: {result.method_used} grasps (region in green: {inp.region_label})")
            save_png(folder / CONTACT_SHEET_FILE, sheet)
        write_text_atomic(folder / LOG_FILE, "\n".join(log) + "\n")
    summary["run_dir"] = str(folder)
    summary["best"] = [{"label": g.label, "score": g.score, "passed": g.validated, "reason": g.validation.reason,
                        **({"obstacle_clearance_m": clearances[i]} if clearances else {})} for i, g in enumerate(validated)]
    return summary


def _obstacle_clearances(inp: GraspInput, grasps: list) -> list[dict[str, float]]:
    """Per grasp (at its squeeze command, in the capture's world): each other known object's smallest
    distance to the hand's proxy spheres (m, negative = overlapping); empty without obstacles."""
    if not inp.obstacles_world or inp.T_world_obj is None or not grasps:
        return []
    import trimesh

    from zerodex.grasp import HandModel

    hand = HandModel.load()
    out = []
    for g in grasps:
        centres, radii = hand.proxy_world(inp.T_world_obj @ g.T_obj_palm, g.q_squeeze_rad)
        per = {}
        for name, mesh in inp.obstacles_world.items():
            _, dist, _ = trimesh.proximity.closest_point(mesh, centres)
            inside = mesh.contains(centres) if mesh.is_watertight else np.zeros(len(centres), dtype=bool)
            per[name] = float((np.where(inside, -dist, dist) - radii).min())
        out.append(per)
    return out


def _print_table(summary: dict) -> None:
    from rich.table import Table

    table = Table(title=f"grasp generate: {summary['object']} (region: {summary['region']['label']})")
    for col in ("#", "grasp", "score", "validation"):
        table.add_column(col)
    for i, g in enumerate(summary["best"]):
        table.add_row(str(i), g["label"], f"{g['score']:.2f}", "[green]pass[/]" if g["passed"] else (g["reason"] or ""))
    console.print(table)
    c = summary["counts"]
    console.print(f"{c['passed']} of {c['validated']} validated grasps hold; {c['candidates']} candidates by "
                  f"{summary['method_used']} ({summary['times_s']['generate']:.1f} s generate, "
                  f"{summary['times_s']['validate']:.1f} s validate)", markup=False, highlight=False)


def _contact_sheet(inp: GraspInput, grasps, title: str):
    """Each grasp from the two `SHEET_VIEWS`, in a scene with the hand's visual meshes."""
    from zerodex.contact_sheet import contact_sheet
    from zerodex.grasp import GraspScene
    from zerodex.grasp.render import render_grasp

    scene = GraspScene(inp.object, visual=True)
    images: dict[str, np.ndarray] = {}
    for i, g in enumerate(grasps):
        verdict = "pass" if g.validated else "fail"
        for az, el in SHEET_VIEWS:
            images[f"#{i} {g.label} {verdict} (az {az:.0f})"] = render_grasp(
                scene, g, az, el, width=400, height=300, region_points_obj=inp.region_points_obj)
    return contact_sheet(images, columns=2, title=title)
