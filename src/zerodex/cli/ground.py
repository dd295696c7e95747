"""`zerodex ground` (any capture) and `zerodex demo` (the embedded default scene, simulated VLM)."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape
from rich.table import Table

from zerodex.cli.common import EXIT_NOTHING_GROUNDED, console, err_console, print_json, run_dir_option
from zerodex.errors import ZeroDexError

SIM_LABEL = "simulated VLM"
#: Fewest views `zerodex ground` accepts: a point is lifted from two or more (the demo renders 2 to 6).
MIN_VIEWS = 2


class NothingGroundedError(ZeroDexError):
    """A grounding run completed (its run directory is written) but no keypoint has a 3D point."""

    exit_code = EXIT_NOTHING_GROUNDED


def ground(
    capture: Path = typer.Option(..., "--capture", help="Capture directory (rig.json, images/, optional depth/, objects/)."),
    instruction: str | None = typer.Option(None, "--instruction", help="Task in words (default: the capture's instruction.txt)."),
    vlm: str = typer.Option("sim", "--vlm", help="sim (needs a simulated capture), gemini or openai."),
    views: str | None = typer.Option(None, "--views", help="Number of views (first N of the rig) or comma-separated camera names."),
    out: str | None = typer.Option(None, "--out", help="Run directory (default runs/ground-<timestamp>); a non-empty folder "
                                   "that `zerodex ground` did not write is refused unless --force; never inside the capture."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty --out that zerodex ground did not make (deletes nothing in it)."),
    model: str | None = typer.Option(None, "--model", help="Model name for gemini/openai."),
    base_url: str | None = typer.Option(None, "--base-url", help="Server URL for openai (e.g. http://localhost:8000/v1) or gemini."),
    adapter: str | None = typer.Option(None, "--adapter", help="openai coordinate adapter: yx1000, qwen2.5-vl, qwen3-vl, molmo."),
    profile: str = typer.Option("default", "--profile", help="sim: noise profile (default, perfect, hard) or a TOML path."),
    seed: int = typer.Option(0, "--seed", min=0, help="sim: noise seed (0 or more)."),
    affordance: str | None = typer.Option(None, "--affordance", help="conditioned, plan_only or off (default: the Grounder's)."),
    refine: bool = typer.Option(True, "--refine/--no-refine", help="Collision-aware refinement of placement points."),
    refine_terminal: bool = typer.Option(False, "--refine-terminal", help="Also refine tool terminal points (the tool kept in its current orientation)."),
    mesh_aware: bool = typer.Option(
        True, "--mesh-aware/--free-points",
        help="Re-estimate grasp, functional-tip and placement points on the known objects' meshes (default; the free point is kept in grounding.json).",
    ),
    cache: Path | None = typer.Option(None, "--cache", help="Response cache folder (gemini/openai): repeated runs reuse answers."),
    cache_mode: str = typer.Option("read-write", "--cache-mode", help="read-write, or replay-only (a cache miss is an error)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object (the grounding.json summary) instead of tables."),
) -> None:
    """Ground an instruction on a capture: 3D keypoints, affordance region and refined placements.

    Writes grounding.json, per-view overlays, ray-voting marker images, a contact sheet, a 3D
    picture and the VLM call log under the run directory, and prints its path last.
    """
    from zerodex.capture import load_capture
    from zerodex.known_objects import load_known_objects
    from zerodex.run_folder import RunFolder

    if instruction is not None and not instruction.strip():
        raise ZeroDexError("--instruction: empty; say the task in words, or leave --instruction out to use the capture's instruction.txt")
    run_dir = run_dir_option(out, Path("runs") / f"ground-{time.strftime('%Y%m%d-%H%M%S')}")
    _refuse_out_in_input(run_dir, capture, "--capture")
    cap = load_capture(capture)
    cap = _select_views(cap, views)
    known = load_known_objects(capture)
    scene = None
    if vlm == "sim":
        from zerodex.sim.rebuild import rebuild_scene

        _check_profile(profile)
        scene = rebuild_scene(cap)
    with RunFolder.open(run_dir, "ground", force=force, keep=(cache,) if cache is not None else ()) as run:
        backend = _backend(vlm, scene, run_dir, model=model, base_url=base_url, adapter=adapter, profile=profile, seed=seed,
                           cache=cache, cache_mode=cache_mode)
        truth = scene.targets_world() if scene is not None else None
        result = _run_and_report(cap, known, backend, run.path, instruction, affordance, refine, json_out, truth, refine_terminal, mesh_aware)
    _exit_if_nothing_grounded(result, run_dir)


def demo(
    scenario: str | None = typer.Option(None, "--scenario", help="Scenario (default: the embedded default scene)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Scene and noise seed (0 or more)."),
    views: int = typer.Option(5, "--views", help="Number of cameras (2 to 6)."),
    profile: str = typer.Option("default", "--profile", help="Simulated VLM noise profile (default, perfect, hard) or a TOML path."),
    out: str = typer.Option("runs/demo", "--out", help="Run directory; a non-empty folder that `zerodex demo` did not write is refused unless --force."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty --out that zerodex demo did not make (deletes nothing in it)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
) -> None:
    """Render the default simulated scene, ground it with the simulated VLM, compare with ground truth."""
    from zerodex.capture import save_capture
    from zerodex.known_objects import save_known_objects
    from zerodex.run_folder import RunFolder
    from zerodex.sim.known import known_objects_from_scene
    from zerodex.sim.scenarios import DEFAULT_SCENARIO, get_scenario
    from zerodex.sim.scene import make_scene

    if not 2 <= views <= 6:
        raise ZeroDexError(f"--views {views}: the demo renders 2 to 6 cameras")
    name = scenario or DEFAULT_SCENARIO
    get_scenario(name)  # an unknown name, a broken profile: one line before any rendering
    _check_profile(profile)
    run_dir = run_dir_option(out, Path("runs/demo"))
    with RunFolder.open(run_dir, "demo", force=force) as run:
        with err_console.status(f"rendering scenario '{name}' seed {seed} with {views} cameras"):
            scene = make_scene(name, seed, n_cameras=views)
            cap = scene.capture()
            known = known_objects_from_scene(scene)
            with RunFolder.open(run.path / "capture", "demo", force=force):
                save_capture(cap, run.path / "capture", remove_stale=False)
                save_known_objects(known, run.path / "capture")
        backend = _backend("sim", scene, run.path, profile=profile, seed=seed)
        result = _run_and_report(cap, known, backend, run.path, None, None, True, json_out, scene.targets_world())
    _exit_if_nothing_grounded(result, run_dir)


# ------------------------------------------------------------------------------------- helpers
def _select_views(cap: Any, views: str | None) -> Any:
    names = list(cap.rig.names)
    if views is None:
        if len(names) < MIN_VIEWS:
            raise ZeroDexError(f"{cap.source}: the capture has {len(names)} camera; grounding needs at least {MIN_VIEWS} views")
        return cap
    if not views.strip():
        raise ZeroDexError(f"--views: empty; give a number of views ({MIN_VIEWS} to {len(names)}) or camera names "
                           f"(capture has {', '.join(names)})")
    if re.fullmatch(r"\d+", views.strip()):
        n = int(views)
        if n < MIN_VIEWS:
            raise ZeroDexError(f"--views {n}: grounding needs at least {MIN_VIEWS} views (a point is lifted from two or more)")
        if n > len(names):
            raise ZeroDexError(f"--views {n}: the capture has {len(names)} camera(s)")
        chosen = names[:n]
    else:
        chosen = [v.strip() for v in views.split(",") if v.strip()]
        if not chosen:
            raise ZeroDexError(f"--views: no camera named in {views!r} (capture has {', '.join(names)})")
        unknown = [v for v in chosen if v not in names]
        if unknown:
            raise ZeroDexError(f"--views: unknown camera(s) {', '.join(unknown)} (capture has {', '.join(names)})")
        twice = sorted({v for v in chosen if chosen.count(v) > 1})
        if twice:
            raise ZeroDexError(f"--views: camera {', '.join(repr(v) for v in twice)} is named more than once")
        if len(chosen) < MIN_VIEWS:
            raise ZeroDexError(f"--views {views}: grounding needs at least {MIN_VIEWS} views (a point is lifted from two or more)")
    return cap.subset(chosen)


def _refuse_out_in_input(run_dir: Path, input_dir: Path, option: str) -> None:
    """A command never writes into its input: `--out` may not be `input_dir` or lie inside it."""
    out_r, in_r = run_dir.resolve(), Path(input_dir).resolve()
    if out_r == in_r or in_r in out_r.parents:
        raise ZeroDexError(f"--out {run_dir}: inside {option} {input_dir}, an input the command must not write into; "
                           "name a run directory outside it")


def _check_profile(profile: str) -> None:
    """Load the simulated VLM's noise profile now, so that a bad one fails before any work."""
    from zerodex.sim.sim_vlm.profile import load_profile

    load_profile(profile)


def _exit_if_nothing_grounded(result: Any, run_dir: Path) -> None:
    """A run that completed but grounded no keypoint exits with EXIT_NOTHING_GROUNDED (its files are written)."""
    if not any(k.point_world is not None for k in result.keypoints):
        raise NothingGroundedError(f"no keypoint was grounded ({len(result.keypoints)} asked for); "
                                   f"the run directory {run_dir} says why")


def _backend(vlm: str, scene: Any, run_dir: Path, **kw: Any) -> Any:
    from zerodex.cli.backends import make_backend
    from zerodex.vlm.calllog import CallLog

    log = CallLog(Path(run_dir) / "vlm_calls.jsonl")
    cache = None
    if kw.get("cache") is not None and vlm != "sim":
        from zerodex.vlm.cache import ResponseCache

        cache = ResponseCache(kw["cache"], mode=kw.get("cache_mode", "read-write"))
    return make_backend(vlm, model=kw.get("model"), base_url=kw.get("base_url"), adapter=kw.get("adapter"), call_log=log,
                        cache=cache, truth=scene, profile=kw.get("profile", "default"), seed=kw.get("seed", 0))


def _run_and_report(cap, known, backend, run_dir: Path, instruction, affordance, refine, json_out, truth, refine_terminal=False, mesh_aware=True) -> Any:
    """Ground, write the run directory's files, print the results; returns the GroundingResult."""
    import asyncio

    from zerodex.grounding.grounder import Grounder, GrounderConfig
    from zerodex.grounding.report import grounding_to_dict, write_grounding_run
    from zerodex.vlm.calllog import summarize_calls

    cfg_kwargs: dict[str, Any] = {"refine": refine, "refine_terminal": refine_terminal, "mesh_aware": mesh_aware}
    if affordance:
        cfg_kwargs["affordance"] = affordance
    grounder = Grounder(backend, GrounderConfig(**cfg_kwargs))
    simulated = backend.name == "sim"
    label = f"{SIM_LABEL} ({backend.model})" if simulated else f"{backend.name} {backend.model}"

    async def go():
        try:
            return await grounder.ground(cap, known, instruction)
        finally:
            await backend.aclose()

    start = time.perf_counter()
    with err_console.status(f"grounding with {label}"):
        result = asyncio.run(go())
    wall_s = time.perf_counter() - start
    calls = summarize_calls(backend.call_log.records) if backend.call_log is not None else []
    vlm_doc = {"backend": backend.name, "model": backend.model, "simulated": simulated, "label": label}
    errors = None
    if truth is not None:
        from zerodex.bench.keypoint_truth import keypoint_errors

        errors = keypoint_errors(result, truth)
    extra = {"wall_s": wall_s, "errors_vs_ground_truth": errors} if errors is not None else {"wall_s": wall_s}
    path = write_grounding_run(run_dir, result, cap, known, vlm_doc, calls, extra, remove_stale=False)
    if json_out:
        doc = grounding_to_dict(result, vlm_doc, calls)
        doc.update(extra)
        doc["run_dir"] = str(run_dir)
        print_json(doc)
        return result
    table = Table(title=escape(f"Grounded keypoints ({label})"))
    for col in ("keypoint", "method", "support", "world point (m)", "refined move (cm)") + (("error vs truth (cm)",) if errors else ()):
        table.add_column(col)
    moves = {r.keypoint: r.refinement.move_m for r in result.refinements if r.refinement is not None}
    for i, k in enumerate(result.keypoints):
        p = "failed: " + (k.failure or "") if k.point_world is None else "(" + ", ".join(f"{x:+.3f}" for x in k.point_world) + ")"
        mv = moves.get(k.target.name)
        if mv is None:
            move = "-"
        elif not any(mv):
            move = "none needed"
        else:
            move = ", ".join(f"{x * 100:+.0f}" for x in mv)
        row = [k.target.name, k.method, f"{k.lift.support}/{k.lift.num_views}", p, move]
        if errors:
            e = errors[i]["error_m"]
            row.append("-" if e is None else f"{e * 100:.2f}")
        table.add_row(*(escape(c) for c in row))
    console.print(table)
    aff = result.affordance
    if aff is not None:
        if aff.region is not None:
            console.print(escape(f"affordance region ({aff.mode}): {len(aff.region.vertex_indices)} vertices of '{aff.object_name}' "
                          f"from {len(aff.region.views_used)} views"))
        else:
            console.print(escape(f"affordance region ({aff.mode}): none ({aff.failure})"))
    for f in result.failures:
        console.print(f"[yellow]note:[/] {escape(f)}", highlight=False)
    console.print(f"{len(result.keypoints)} keypoint(s), reference view '{result.reference_view}', mode {result.mode}, "
                  f"{result.vlm_calls} VLM calls in {len(result.rounds)} rounds, {wall_s:.2f} s"
                  + (f"  [{SIM_LABEL}: a seeded noise model of a VLM, not a VLM]" if simulated else ""), highlight=False, markup=False)
    console.print(str(path.parent), highlight=False, markup=False)
    return result
