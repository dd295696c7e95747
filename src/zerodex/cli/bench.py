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
