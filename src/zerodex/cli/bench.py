"""`zerodex bench ...`: benchmarks that print a table, or one JSON object with --json."""

from __future__ import annotations

import typer

app = typer.Typer(help="Benchmarks: each prints a table (or one JSON object with --json) and the machine it ran on.", no_args_is_help=True)


@app.command("triangulation")
def triangulation(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    points: int = typer.Option(500, "--points", min=1, help="Points per configuration (views x noise x outliers)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the synthetic rigs, points, noise and outliers."),
) -> None:
    """Robust lift vs all-view DLT, OpenCV and pycolmap on seeded synthetic table rigs (2-6 views)."""
    from rich.progress import Progress

    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.bench.triangulation import report_table, report_to_json, run_triangulation_bench, summary_line
    from zerodex.cli.common import console, err_console, print_json

    with Progress(console=err_console, transient=True) as bar:
        task = bar.add_task("triangulation configurations", total=None)
        report = run_triangulation_bench(points=points, seed=seed, progress=lambda done, total: bar.update(task, completed=done, total=total))
    machine = machine_info()
    if json_out:
        print_json(report_to_json(report, machine))
        return
    console.print(report_table(report))
    for note in report.notes:
        console.print(f"note: {note}", highlight=False)
    console.print(machine_line(machine), highlight=False)
    console.print(summary_line(report, points=points, seed=seed), highlight=False)


@app.command("vlm")
def vlm(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    queries: int = typer.Option(40, "--queries", min=1, help="Number of queries in the batch."),
    concurrency: int = typer.Option(8, "--concurrency", min=1, help="Queries in flight at once."),
    latency_s: float = typer.Option(0.5, "--latency-s", min=0.0, help="Simulated model latency per call, seconds."),
    mode: str = typer.Option("loopback", "--mode", help="loopback (openai client + loopback stub server) or wrapper (LatencyBackend only)."),
) -> None:
    """VLM orchestration overhead: a batch of queries against a simulated fixed-latency VLM."""
    from zerodex.bench.machine import machine_line
    from zerodex.bench.vlm import report_table, run_vlm_bench, summary_line
    from zerodex.cli.common import console, print_json

    report = run_vlm_bench(queries=queries, concurrency=concurrency, latency_s=latency_s, mode=mode)
    if json_out:
        print_json(report.to_json())
        return
    console.print(report_table(report))
    console.print(machine_line(), highlight=False)
    console.print(summary_line(report), highlight=False)


@app.command("grounding")
def grounding(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
    episodes: int = typer.Option(5, "--episodes", min=1, help="Seeds per scenario (first seed, first seed + 1, ...)."),
    first_seed: int = typer.Option(0, "--first-seed", min=0, help="The first seed of every scenario."),
    views: str = typer.Option("2,3,5", "--views", help="Comma-separated view counts for ours (2 to 5)."),
    profile: str = typer.Option("default", "--profile", help="Simulated-VLM noise profile (default, perfect, hard or a TOML path)."),
    scenarios: str = typer.Option("", "--scenarios", help="Comma-separated scenario names (default: the whole suite)."),
    latency_s: float = typer.Option(0.2, "--latency-s", min=0.001, help="Latency per call in the timed runs (reported at 1 s)."),
    timed_episodes: int = typer.Option(1, "--timed-episodes", min=0, help="Episodes per scenario also run with latency, for wall time."),
    compare_affordance: bool = typer.Option(
        False, "--compare-affordance", help="Also run the non-default affordance variant (conditioned boxes): one more Grounder run per view count."
    ),
    jobs: int = typer.Option(1, "--jobs", min=1, help="Episodes run in parallel worker processes (figures unchanged; timings share the CPU)."),
) -> None:
    """Multi-view grounding vs the single-view RGB-D baseline over the scenario suite, with the simulated VLM."""
    from rich.progress import Progress

    from zerodex.bench.grounding_runner import run_grounding_bench
    from zerodex.bench.grounding_tables import (
        affordance_table, footer_lines, goals_table, mesh_aware_table, report_table, report_to_json, scenario_table, summary_line,
    )
    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.cli.common import console, err_console, fail, print_json

    try:
        view_counts = [int(v) for v in views.split(",") if v.strip()]
    except ValueError:
        fail(f"--views must be comma-separated integers, got {views!r}")
    names = [s.strip() for s in scenarios.split(",") if s.strip()] or None
    with Progress(console=err_console, transient=True) as bar:
        task = bar.add_task("grounding episodes", total=None)

        def progress(done: int, total: int, what: str) -> None:
            bar.update(task, completed=done, total=total, description=f"grounding: {what}")

        report = run_grounding_bench(
            scenarios=names, episodes=episodes, views=view_counts, profile=profile,
            latency_s=latency_s, timed_episodes=timed_episodes, first_seed=first_seed, progress=progress,
            compare_affordance=compare_affordance, jobs=jobs,
        )
    machine = machine_info()
    if json_out:
        print_json(report_to_json(report, machine))
        return
    console.print(report_table(report))
    console.print(scenario_table(report))
    console.print(mesh_aware_table(report))
    console.print(goals_table(report))
    console.print(affordance_table(report))
    for line in footer_lines(report):
        console.print(line, highlight=False)
    console.print(machine_line(machine), highlight=False)
    console.print(summary_line(report), highlight=False)


@app.command("render")
def render(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    scenario: str = typer.Option("throw_away_trash", "--scenario", help="Scenario to render (default: the default scenario)."),
    rounds: int = typer.Option(10, "--rounds", min=1, help="Renders of every camera per mode."),
    cameras: int = typer.Option(5, "--cameras", min=1, max=6, help="Cameras of the default rig."),
    shadows: bool = typer.Option(False, "--shadows", help="Render with shadows (off by default)."),
) -> None:
    """Camera-frames per second at 640x480 for RGB and RGB+depth on a simulated scene."""
    from rich.progress import Progress

    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.bench.render import report_table, report_to_json, run_render_bench, summary_line
    from zerodex.cli.common import console, err_console, print_json

    with Progress(console=err_console, transient=True) as bar:
        task = bar.add_task("rendering", total=None)
        report = run_render_bench(
            scenario=scenario, n_cameras=cameras, rounds=rounds, shadows=shadows,
            progress=lambda done, total: bar.update(task, completed=done, total=total),
        )
    machine = machine_info()
    if json_out:
        print_json(report_to_json(report, machine))
        return
    console.print(report_table(report))
    console.print(machine_line(machine), highlight=False)
    console.print(summary_line(report), highlight=False)


@app.command("motion")
def motion(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    seeds: str = typer.Option("0-19", "--seeds", help="Scene seeds: a range 'a-b' or a comma list."),
    scenarios: str = typer.Option("", "--scenarios", help="Comma list of pick scenarios (default: all five)."),
    suite: str = typer.Option("ours", "--suite", help="ours, motionbenchmaker or all."),
    mbm_dir: str = typer.Option("", "--mbm-dir", help="MotionBenchMaker's resources/panda folder (or ZERODEX_MBM_DIR)."),
    families: str = typer.Option("", "--families", help="Comma list of MotionBenchMaker families (default: all seven)."),
    mbm_limit: int = typer.Option(0, "--mbm-limit", min=0, help="Problems per family (0: all)."),
) -> None:
    """Motion planning on our suite (tracking, transit, tool, select_grasp and infeasible-by-construction
    problems) and on MotionBenchMaker's Panda problems (the external yardstick)."""
    from rich.progress import Progress

    from zerodex.bench import motionbenchmaker as mbm
    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.bench.motion import PICK_SCENARIOS, MotionBenchReport, report_table, report_to_json, run_motion_bench
    from zerodex.cli.common import console, err_console, fail, print_json

    if suite not in ("ours", "motionbenchmaker", "all"):
        fail(f"--suite: expected ours, motionbenchmaker or all, got {suite!r}")
    try:
        if "-" in seeds:
            a, b = seeds.split("-", 1)
            seed_list = tuple(range(int(a), int(b) + 1))
        else:
            seed_list = tuple(int(s) for s in seeds.split(",") if s.strip())
    except ValueError:
        fail(f"--seeds: expected 'a-b' or a comma list of integers, got {seeds!r}")
    names = tuple(s.strip() for s in scenarios.split(",") if s.strip()) or PICK_SCENARIOS
    unknown = [n for n in names if n not in PICK_SCENARIOS]
    if unknown:
        fail(f"--scenarios: unknown pick scenario(s) {unknown}; known: {', '.join(PICK_SCENARIOS)}")
    fams = tuple(s.strip() for s in families.split(",") if s.strip()) or mbm.FAMILIES
    mbm_folder, mbm_note = None, None
    if suite in ("motionbenchmaker", "all"):
        try:
            mbm_folder = mbm.resolve_mbm_dir(mbm_dir or None)
        except mbm.MbmError as exc:
            if suite == "motionbenchmaker":
                fail(str(exc))
            mbm_note = f"motionbenchmaker skipped: {exc}"
    report = MotionBenchReport()
    mbm_report = None
    with Progress(console=err_console, transient=True) as bar:
        if suite in ("ours", "all"):
            task = bar.add_task("motion problems (scenes)", total=None)
            report = run_motion_bench(names, seed_list, progress=lambda done, total: bar.update(task, completed=done, total=total))
        if mbm_folder is not None:
            task2 = bar.add_task("MotionBenchMaker problems", total=None)
            try:
                mbm_report = mbm.run_mbm_bench(mbm_folder, fams, mbm_limit or None,
                                               progress=lambda done, total: bar.update(task2, completed=done, total=total))
            except mbm.MbmError as exc:
                fail(str(exc))
    machine = machine_info()
    if json_out:
        doc = report_to_json(report, machine) if suite != "motionbenchmaker" else {
            "machine": report_to_json(report, machine)["machine"], "results": [], "failures": [], "skipped": []}
        if mbm_report is not None:
            doc["results"] = doc["results"] + mbm.report_rows(mbm_report)
            doc["mbm_failures"] = mbm.report_failures(mbm_report)
            doc["mbm_dir"] = mbm_report.mbm_dir
        if mbm_note:
            doc["skipped"] = list(doc.get("skipped", [])) + [mbm_note]
        print_json(doc)
        return
    if suite != "motionbenchmaker":
        console.print(report_table(report))
        for line in report.skipped:
            console.print(f"skipped: {line}", highlight=False, markup=False)
    if mbm_report is not None:
        console.print(mbm.report_table(mbm_report))
    if mbm_note:
        console.print(mbm_note, highlight=False, markup=False)
    console.print(machine_line(machine), highlight=False)

from zerodex.cli import bench_grasp as _bench_grasp  # noqa: E402,F401  (registers `zerodex bench grasp`)
from zerodex.cli import bench_tasks as _bench_tasks  # noqa: E402,F401  (registers `zerodex bench tasks`)
from zerodex.cli import bench_long_horizon as _bench_long_horizon  # noqa: E402,F401  (registers `zerodex bench long-horizon`)


@app.command("edge-pinch")
def edge_pinch(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    seed: int = typer.Option(101, "--seed", min=0, help="throw_away_trash seed whose wrapper is put over the edge "
                             "(101: a tuning seed; the figures in docs/grasp.md)."),
    pitches: str = typer.Option("25,20", "--pitches", help="Palm pitches from palm-down, fingers up, in the order "
                                "tried (deg, a comma list)."),
    squeeze_rad: float = typer.Option(0.1, "--squeeze", help="Squeeze past contact on every DoF that touched (rad)."),
    thumb_squeeze_rad: float | None = typer.Option(None, "--thumb-squeeze", help="The thumb bend's squeeze when it "
                                                   "differs (rad; default: --squeeze)."),
    placements: int = typer.Option(6, "--placements", min=1, max=6, help="How many of the six poses to run, in order."),
) -> None:
    """The edge pinch in physics: the wrapper put over the table's edge at up to six poses, the pipeline's
    edge pinch on each (simulated VLM), in the bin or not by the simulator."""
    from rich.progress import Progress

    from zerodex.bench.edge_pinch import PLACEMENTS, report_table, report_to_json, run_edge_pinch_bench
    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.cli.common import console, err_console, fail, print_json
    from zerodex.grasp.edge_pinch import EdgePinchSettings
    from zerodex.grasp.errors import GraspError

    try:
        pitches_deg = tuple(float(v) for v in pitches.split(",") if v.strip())
    except ValueError:
        fail(f"--pitches: expected a comma list of numbers, got {pitches!r}")
    try:
        pinch = EdgePinchSettings(pitches_deg=pitches_deg, squeeze_rad=squeeze_rad,
                                  thumb_squeeze_rad=thumb_squeeze_rad)
    except GraspError as exc:
        fail(str(exc))
    with Progress(console=err_console, transient=True) as bar:
        task = bar.add_task("edge pinches in physics", total=None)
        report = run_edge_pinch_bench(seed=seed, pinch=pinch, placements=PLACEMENTS[:placements],
                                      progress=lambda done, total: bar.update(task, completed=done, total=total))
    machine = machine_info()
    if json_out:
        print_json(report_to_json(report, machine))
        return
    console.print(report_table(report))
    console.print(f"{report.successes} of {len(report.episodes)} in the bin; {report.wall_s:.0f} s", highlight=False)
    console.print(machine_line(machine), highlight=False)
