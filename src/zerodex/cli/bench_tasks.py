"""`zerodex bench tasks`: the task benchmark (docs/tasks.md); registered on `zerodex bench`."""

from __future__ import annotations

import typer

from zerodex.cli.bench import app


@app.command("tasks")
def tasks(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    episodes: int = typer.Option(20, "--episodes", min=1, help="Seeds per scenario and arm (seeds first-seed .. first-seed+N-1)."),
    first_seed: int = typer.Option(0, "--first-seed", min=0, help="First seed (tune on others: 100 and up)."),
    scenarios: str = typer.Option("", "--scenarios", help="Comma list (default: every single-step scenario)."),
    arms: str = typer.Option("ours:3,ours:5,rgbd_stereo:5", "--arms", help="Comma list of method:views (ours, rgbd_stereo or rgbd_exact: the single-view baseline with the renderer's exact depth)."),
    executor: str = typer.Option("local", "--executor", help="local (a process pool here) or ray (RAY_ADDRESS, else a local Ray)."),
    workers: int = typer.Option(2, "--workers", min=1, help="Processes for --executor local; the CPUs of the local Ray cluster that --executor ray starts without RAY_ADDRESS."),
    runs_dir: str | None = typer.Option(None, "--runs-dir", help="Keep every episode's run folder here (default: a temporary folder)."),
    video: bool = typer.Option(False, "--video", help="Record each episode's MP4 (needs --runs-dir)."),
) -> None:
    """Task success per single-step scenario for ours (3 and 5 views) and the RGB-D stereo baseline,
    with the same grasp, motion and execution; failure breakdown by stage; simulated VLM."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from zerodex.bench.episode import SINGLE_STEP_SCENARIOS
    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.bench.tasks import TaskBenchSettings, report_to_json, run_task_bench
    from zerodex.cli.common import console, err_console, fail, print_json
    from zerodex.execution.pipeline import GROUNDING_METHODS

    chosen = tuple(s.strip() for s in scenarios.split(",") if s.strip()) or SINGLE_STEP_SCENARIOS
    from zerodex.sim.scenarios import get_scenario

    for name in chosen:
        get_scenario(name)
    arm_list = []
    for item in (a.strip() for a in arms.split(",") if a.strip()):
        method, _, views = item.partition(":")
        if method not in GROUNDING_METHODS or not views.isdigit() or not 2 <= int(views) <= 6:
            fail(f"--arms {item!r}: use method:views with method {', '.join(GROUNDING_METHODS)} and 2 to 6 views")
        arm_list.append((method, int(views)))
    if executor not in ("local", "ray"):
        fail(f"--executor {executor!r}: choose local or ray")
    if video and runs_dir is None:
        fail("--video: give --runs-dir to keep the videos")
    settings = TaskBenchSettings(scenarios=chosen, seeds=tuple(range(first_seed, first_seed + episodes)), arms=tuple(arm_list),
                                 workers=workers, executor=executor, runs_dir=runs_dir, video=video)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err_console, transient=True) as bar:
        task = bar.add_task("episodes", total=len(chosen) * len(arm_list) * episodes)

        def progress(done: int, total: int, doc: dict) -> None:
            bar.update(task, completed=done, description=f"{doc['scenario']} {doc['grounding_method']} seed {doc['seed']}")

        report = run_task_bench(settings, progress)
    machine = machine_info()
    if json_out:
        print_json(report_to_json(report, machine))
        return
    table = Table(title="Task success (simulated VLM, default profile)")
    for col in ("scenario", "method", "views", "successes", "success", "failures", "wall s/episode"):
        table.add_column(col)
    for row in report.results:
        failures = ", ".join(f"{k} {v}" for k, v in sorted(row["failures"].items(), key=lambda kv: -kv[1])) or "-"
        table.add_row(row["scenario"], row["method"], str(row["views"]), f"{row['successes']}/{row['episodes']}",
                      f"{row['success_frac']:.2f}", failures, f"{row['wall_s_per_episode']:.0f}")
    console.print(table)
    stages = ", ".join(f"{k} {v:.1f}" for k, v in report.stage_wall_s.items())
    console.print(f"mean wall time per stage (s): {stages}", highlight=False, markup=False)
    console.print(f"frozen scenario/physics hash {report.frozen_hash}; {report.wall_s:.0f} s in all", highlight=False, markup=False)
    console.print(machine_line(machine), highlight=False)
