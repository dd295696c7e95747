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
