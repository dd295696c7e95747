"""`zerodex ground` (any capture) and `zerodex demo` (the embedded default scene, simulated VLM)."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape
from rich.table import Table

from zerodex.cli.common import console, err_console, print_json

SIM_LABEL = "simulated VLM"


def ground(
    capture: Path = typer.Option(..., "--capture", help="Capture directory (rig.json, images/, optional depth/, objects/)."),
    instruction: str | None = typer.Option(None, "--instruction", help="Task in words (default: the capture's instruction.txt)."),
    vlm: str = typer.Option("sim", "--vlm", help="sim (needs a simulated capture), gemini or openai."),
    views: str | None = typer.Option(None, "--views", help="Number of views (first N of the rig) or comma-separated camera names."),
    out: Path | None = typer.Option(None, "--out", help="Run directory (default runs/ground-<timestamp>)."),
    model: str | None = typer.Option(None, "--model", help="Model name for gemini/openai."),
    base_url: str | None = typer.Option(None, "--base-url", help="Server URL for openai (e.g. http://localhost:8000/v1) or gemini."),
    adapter: str | None = typer.Option(None, "--adapter", help="openai coordinate adapter: yx1000, qwen2.5-vl, qwen3-vl, molmo."),
    profile: str = typer.Option("default", "--profile", help="sim: noise profile (default, perfect, hard) or a TOML path."),
    seed: int = typer.Option(0, "--seed", help="sim: noise seed."),
    affordance: str | None = typer.Option(None, "--affordance", help="conditioned, plan_only or off (default: the Grounder's)."),
    refine: bool = typer.Option(True, "--refine/--no-refine", help="Collision-aware refinement of placement points."),
    refine_terminal: bool = typer.Option(False, "--refine-terminal", help="Also refine tool terminal points (the tool kept in its current orientation)."),
    mesh_aware: bool = typer.Option(False, "--mesh-aware", help="Re-estimate grasp and functional-tip points on the known objects' meshes (keeps the free point)."),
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

    cap = load_capture(capture)
    cap = _select_views(cap, views)
    known = load_known_objects(capture)
    scene = None
    if vlm == "sim":
        from zerodex.sim.rebuild import rebuild_scene

        scene = rebuild_scene(cap)
    run_dir = _prepare_run_dir(out or Path("runs") / f"ground-{time.strftime('%Y%m%d-%H%M%S')}")
    backend = _backend(vlm, scene, run_dir, model=model, base_url=base_url, adapter=adapter, profile=profile, seed=seed,
                       cache=cache, cache_mode=cache_mode)
    truth = scene.targets_world() if scene is not None else None
    _run_and_report(cap, known, backend, run_dir, instruction, affordance, refine, json_out, truth, refine_terminal, mesh_aware)


def demo(
    scenario: str | None = typer.Option(None, "--scenario", help="Scenario (default: the embedded default scene)."),
    seed: int = typer.Option(0, "--seed", help="Scene and noise seed."),
    views: int = typer.Option(5, "--views", help="Number of cameras (2 to 6)."),
    profile: str = typer.Option("default", "--profile", help="Simulated VLM noise profile."),
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Run directory."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
) -> None:
    """Render the default simulated scene, ground it with the simulated VLM, compare with ground truth."""
    from zerodex.capture import save_capture
    from zerodex.known_objects import save_known_objects
    from zerodex.sim.known import known_objects_from_scene
    from zerodex.sim.scenarios import DEFAULT_SCENARIO
    from zerodex.sim.scene import make_scene

    from zerodex.errors import ZeroDexError

    if not 2 <= views <= 6:
        raise ZeroDexError(f"--views {views}: the demo renders 2 to 6 cameras")
    name = scenario or DEFAULT_SCENARIO
    out = _prepare_run_dir(out)
    with err_console.status(f"rendering scenario '{name}' seed {seed} with {views} cameras"):
        scene = make_scene(name, seed, n_cameras=views)
        cap = scene.capture()
        known = known_objects_from_scene(scene)
        save_capture(cap, out / "capture")
        save_known_objects(known, out / "capture")
    backend = _backend("sim", scene, out, profile=profile, seed=seed)
    _run_and_report(cap, known, backend, out, None, None, True, json_out, scene.targets_world())


# ------------------------------------------------------------------------------------- helpers
def _select_views(cap: Any, views: str | None) -> Any:
    if not views:
        return cap
    from zerodex.errors import ZeroDexError

    names = list(cap.rig.names)
    if re.fullmatch(r"\d+", views.strip()):
        n = int(views)
        if not 1 <= n <= len(names):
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
    return cap.subset(chosen)


def _prepare_run_dir(run_dir: Path) -> Path:
    """Create the run directory, or say in one line why `--out` cannot be one."""
    from zerodex.errors import ZeroDexError

    if run_dir.exists() and not run_dir.is_dir():
        raise ZeroDexError(f"--out {run_dir}: exists and is not a directory")
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ZeroDexError(f"--out {run_dir}: cannot create the run directory: {exc}") from None
    return run_dir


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


def _run_and_report(cap, known, backend, run_dir: Path, instruction, affordance, refine, json_out, truth, refine_terminal=False, mesh_aware=False) -> None:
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
    path = write_grounding_run(run_dir, result, cap, known, vlm_doc, calls, extra)
    if json_out:
        doc = grounding_to_dict(result, vlm_doc, calls)
        doc.update(extra)
        doc["run_dir"] = str(run_dir)
        print_json(doc)
        return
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
