"""`zerodex bench long-horizon`: the closed loop over the long scenarios (docs/long-horizon.md); registered on `zerodex bench`."""

from __future__ import annotations

import typer

from zerodex.cli.bench import app


@app.command("long-horizon")
def long_horizon(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    episodes: int = typer.Option(20, "--episodes", min=1, help="Seeds per scenario (first seed, first seed + 1, ...)."),
    first_seed: int = typer.Option(0, "--first-seed", min=0, help="The first seed."),
    perturb: bool = typer.Option(False, "--perturb", help="Let the simulated person move, add or remove objects between steps."),
    scenarios: str = typer.Option("", "--scenarios", help="Comma-separated long scenarios (default: all)."),
    profile: str = typer.Option("long_horizon", "--profile", help="Simulated-VLM profile."),
    out: str = typer.Option(None, "--out", help="Run directory (default runs/bench_long_horizon)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Episodes run at once, each in its own process."),
) -> None:
    """Per scenario: per-step success, end to end, retries, replans, the decisions against the truth (simulated VLM)."""
    from pathlib import Path

    from rich.progress import Progress
    from rich.table import Table

    from zerodex.bench.long_horizon import LONG_SCENARIOS, run_long_horizon_bench
    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.cli.common import console, err_console, fail, print_json, run_dir_option

    names = tuple(s.strip() for s in scenarios.split(",") if s.strip()) or LONG_SCENARIOS
    bad = [n for n in names if n not in LONG_SCENARIOS]
    if bad:
        fail(f"--scenarios: not long scenarios {bad}; known: {', '.join(LONG_SCENARIOS)}")
    root = run_dir_option(out, Path("runs/bench_long_horizon"))
    seeds = tuple(range(first_seed, first_seed + episodes))
    with Progress(console=err_console, transient=True) as bar:
        task = bar.add_task("long-horizon episodes", total=len(names) * len(seeds))
        doc = run_long_horizon_bench(names, seeds, perturb, root, profile,
                                     progress=lambda done, total: bar.update(task, completed=done, total=total),
                                     workers=workers)
    machine = machine_info()
    if json_out:
        print_json({"machine": machine, "vlm": doc["vlm"], "results": doc["results"]})
        return
    table = Table(title=f"long horizon ({doc['vlm']})")
    for col in ("scenario", "perturb", "episodes", "step success", "end to end", "retries", "replans", "verifier errors", "recovered", "s/episode"):
        table.add_column(col)
    for r in doc["results"]:
        rec = r["recovered_after_verifier_error_frac"]
        table.add_row(r["scenario"], str(r["perturb"]), str(r["episodes"]), " ".join(f"{k}/{n}" for k, n in r["step_success"]),
                      f"{r['end_to_end_success_frac']:.2f}", f"{r['retries_mean']:.2f}", f"{r['replans_mean']:.2f}",
                      str(r["verifier_errors"]), "-" if rec is None else f"{rec:.2f}", f"{r['wall_s_per_episode']:.0f}")
    console.print(table)
    for r in doc["results"]:
        for e in r.get("errors", []):
            console.print(f"{r['scenario']} seed {e['seed']} crashed: {e['error']}", highlight=False, markup=False)
    console.print(machine_line(machine), highlight=False)
    console.print(str(root), highlight=False, markup=False)
