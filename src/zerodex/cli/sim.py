"""`zerodex sim ...`: list the scenarios, render captures and contact sheets of simulated scenes."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path
from typing import Any

import typer

from zerodex.cli.common import console, err_console, fail, print_json

app = typer.Typer(help="The simulated tabletop: scenarios, captures and contact sheets.", no_args_is_help=True)

#: Where `sim render` writes when no --out is given.
DEFAULT_RUNS_DIR = Path("runs") / "sim-render"
CONTACT_SHEET_FILE = "contact_sheet.png"
#: Largest image side `sim render` offers: MuJoCo's offscreen buffer fails (a FatalError) far beyond it.
MAX_IMAGE_SIDE_PX = 4096


@app.command("list")
def list_cmd(json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table.")) -> None:
    """Table of the registered scenarios: mode, instruction, objects and success conditions.

    The success column words each condition from the fields `evaluate_success` judges
    (`condition_summary`), so what is printed is what the benchmarks evaluate.
    """
    from rich.table import Table

    from zerodex.sim.ground_truth import condition_summary
    from zerodex.sim.scenarios import get_scenario, list_scenarios

    scenarios = [get_scenario(n) for n in list_scenarios()]
    if json_out:
        print_json(
            {
                "scenarios": [
                    {
                        "name": s.name,
                        "mode": s.spec.mode,
                        "skill": s.spec.skill,
                        "instructions": list(s.spec.instructions),
                        "steps": list(s.spec.steps),
                        "objects": {o.name: o.categories for o in s.spec.objects},
                        "roles": dict(s.spec.roles),
                        "targets": {k: {"objects": t.objects, "part": t.part} for k, t in s.spec.targets.items()},
                        "success": [
                            {
                                "kind": c.kind,
                                "summary": condition_summary(c),
                                "description": c.description,
                                "needs_history": c.needs_history,
                                "condition": c.model_dump(exclude={"description"}),
                            }
                            for c in s.spec.success
                        ],
                        "description": s.description,
                        "source": s.source,
                    }
                    for s in scenarios
                ]
            }
        )
        return
    table = Table(title="ZeroDex simulated scenarios")
    table.add_column("scenario", no_wrap=True)
    for col in ("mode", "instruction", "objects", "success when (all of)"):
        table.add_column(col, overflow="fold")
    for s in scenarios:
        objects = ", ".join(
            f"{o.name} ({'/'.join(o.categories)})" if o.categories != [o.name] else o.name for o in s.spec.objects
        )
        d = s.spec.distractors
        if d.count[1] > 0:
            objects += f", {d.count[0]}-{d.count[1]} distractors"
        mode = s.spec.mode + (f" ({s.spec.skill})" if s.spec.skill else "")
        table.add_row(s.name, mode, s.instruction, objects, "; ".join(f"{c.kind}: {condition_summary(c)}" for c in s.spec.success))
    console.print(table)
    console.print(f"{len(scenarios)} scenarios; `zerodex sim render --scenario NAME --seed N` renders one", highlight=False)


@app.command("render")
def render_cmd(
    scenario: str = typer.Option(None, "--scenario", "-s", help="Scenario name (see `zerodex sim list`)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the scenario's randomization (0 or more)."),
    all_scenarios: bool = typer.Option(False, "--all", help="Render every scenario (seeds --seed .. --seed + --seeds - 1)."),
    seeds: int | None = typer.Option(None, "--seeds", min=1, help="With --all: how many consecutive seeds per scenario (default 1)."),
    out: str | None = typer.Option(None, "--out", "-o", help=f"Output folder (default {DEFAULT_RUNS_DIR}/<scenario>-seed<N>); "
                                   "a non-empty folder that `sim render` did not write is refused unless --force."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty --out that sim render did not make (deletes nothing in it)."),
    cameras: int = typer.Option(5, "--cameras", min=1, max=6, help="Cameras of the default rig (1 to 6)."),
    width: int = typer.Option(640, "--width", min=16, max=MAX_IMAGE_SIDE_PX, help=f"Image width in pixels (16 to {MAX_IMAGE_SIDE_PX})."),
    height: int = typer.Option(480, "--height", min=16, max=MAX_IMAGE_SIDE_PX, help=f"Image height in pixels (16 to {MAX_IMAGE_SIDE_PX})."),
    depth: bool = typer.Option(True, "--depth/--no-depth", help="Write depth maps (depth/<camera>.npy)."),
    shadows: bool = typer.Option(False, "--shadows", help="Render shadows (slower)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Render a scenario (or the whole suite) into capture folders with a contact sheet of all views."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )
    from rich.table import Table

    from zerodex.sim.scenarios import get_scenario, list_scenarios

    from zerodex.run_folder import RunFolder

    if all_scenarios == (scenario is not None):
        fail("give either --scenario NAME or --all")
    if seeds is not None and not all_scenarios:
        fail("--seeds counts seeds per scenario with --all; with --scenario, give one --seed")
    if out is not None and not out.strip():
        fail("--out: an empty path; name a folder (or leave --out out for the default)")
    if all_scenarios:
        jobs = [(name, s) for name in list_scenarios() for s in range(seed, seed + (seeds or 1))]
        root = Path(out) if out is not None else DEFAULT_RUNS_DIR / "suite"
        dirs = [root / name / f"seed{s}" for name, s in jobs]
    else:
        get_scenario(scenario)  # a clear error for an unknown name before any work
        jobs = [(scenario, seed)]
        root = Path(out) if out is not None else DEFAULT_RUNS_DIR / f"{scenario}-seed{seed}"
        dirs = [root]
    results: list[dict[str, Any]] = []
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    suite = RunFolder.open(root, "sim render", force=force) if all_scenarios else nullcontext()
    with suite, Progress(*columns, console=err_console, transient=True, disable=len(jobs) == 1) as bar:
        task = bar.add_task("rendering scenes", total=len(jobs))
        for (name, s), folder in zip(jobs, dirs):
            bar.update(task, description=f"{name} seed {s}")
            results.append(render_scene_to(name, s, folder, cameras, width, height, depth, shadows, force=force))
            bar.advance(task)
    if json_out:
        print_json({"out": str(root), "captures": results})
        return
    table = Table(title=f"{len(results)} simulated capture(s)")
    for col in ("scenario", "seed", "objects", "cameras", "settled (s)", "max penetration (mm)", "success", "folder"):
        table.add_column(col, overflow="fold")
    for r in results:
        table.add_row(
            r["scenario"], str(r["seed"]), str(r["objects"]), str(r["cameras"]), f"{r['settle_time_s']:.2f}",
            f"{r['max_penetration_m'] * 1e3:.3f}", str(r["success"]), r["path"],
        )
    console.print(table)
    console.print(
        f"{len(results)} capture(s) of {len({r['scenario'] for r in results})} scenario(s), "
        f"{cameras} camera(s) at {width}x{height}, contact sheets in {CONTACT_SHEET_FILE}",
        highlight=False,
    )
    console.print(str(root), highlight=False)


def render_scene_to(
    scenario: str,
    seed: int,
    folder: Path,
    n_cameras: int = 5,
    width: int = 640,
    height: int = 480,
    depth: bool = True,
    shadows: bool = False,
    force: bool = False,
) -> dict[str, Any]:
    """Build, render and save one scene as a capture folder with its contact sheet; returns a summary.

    The folder is a run folder of `sim render` (see `zerodex.run_folder`): refused when it holds
    files sim render did not write (unless `force`), marked incomplete until the last file is
    written, so that an interrupted render never leaves a capture that loads."""
    from zerodex.run_folder import RunFolder
    from zerodex.sim.scene import make_scene

    with RunFolder.open(folder, "sim render", force=force):
        scene = make_scene(scenario, seed, n_cameras=n_cameras, width=width, height=height)
        try:
            return _render_and_save(scene, scenario, seed, folder, depth, shadows)
        finally:
            scene.close()


def _render_and_save(scene: Any, scenario: str, seed: int, folder: Path, depth: bool, shadows: bool) -> dict[str, Any]:
    from zerodex.capture import contact_sheet, save_capture, save_png
    from zerodex.known_objects import save_known_objects
    from zerodex.sim.errors import SimError
    from zerodex.sim.known import known_objects_from_scene

    views = scene.render(depth=depth, segmentation=True, shadows=shadows)
    capture = scene.capture(views, depth=depth)
    try:
        # stale files of an earlier render were removed when the run folder was opened; nothing
        # else in the folder is ours to delete
        save_capture(capture, folder, remove_stale=False)
        save_known_objects(known_objects_from_scene(scene), folder)
        save_png(folder / CONTACT_SHEET_FILE, contact_sheet(capture, columns=3))
    except OSError as exc:  # a user's --out that cannot hold a folder: one line, not a traceback
        raise SimError(f"{folder}: cannot write the capture: {exc.strerror or exc}") from None
    return {
        "scenario": scenario,
        "seed": seed,
        "path": str(folder),
        "contact_sheet": str(folder / CONTACT_SHEET_FILE),
        "cameras": len(scene.rig),
        "objects": len(scene.world.objects),
        "settle_time_s": scene.settle_report.sim_time_s,
        "max_penetration_m": scene.settle_report.max_penetration_m,
        "success": bool(capture.scene["evaluation"]["success"]) if capture.scene else None,
    }
