"""`zerodex bench grasp`: the grasp benchmark (docs/grasp.md, "Benchmark"); registered on `zerodex bench`."""

from __future__ import annotations

import typer

from zerodex.cli.bench import app


@app.command("grasp")
def grasp(
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    quick: bool = typer.Option(False, "--quick", help="A small subset (can and mug, seed 0, template and auto, top 2) for tests."),
    seeds: str = typer.Option("0", "--seeds", help="Seeds: 'a-b' or a comma list."),
    categories: str = typer.Option("", "--categories", help="Comma list of library categories (default: every graspable one)."),
    methods: str = typer.Option("", "--methods", help="Comma list of template, optimize, optimize_no_aff, auto (default: all)."),
    regions: str = typer.Option("truth,grounded", "--regions", help="Comma list of truth, grounded."),
    top_k: int = typer.Option(8, "--top-k", min=1, help="Candidates validated per object and method, best first."),
    workers: int = typer.Option(2, "--workers", min=1, help="Validation worker processes."),
    true_mass: bool = typer.Option(False, "--true-mass", help="Validate with the library's true masses (default: estimated from the volume)."),
) -> None:
    """Grasp success, validation rate, contacts in the region, penetration and throughput per method x region."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from zerodex.bench.grasp import METHODS, QUICK, REGIONS, report_to_json, run_grasp_bench
    from zerodex.bench.grasp_objects import graspable_categories
    from zerodex.bench.machine import machine_info, machine_line
    from zerodex.cli.common import console, err_console, fail, print_json
    from zerodex.errors import ZeroDexError

    def items(text: str) -> tuple[str, ...]:
        return tuple(s.strip() for s in text.split(",") if s.strip())

    try:
        if "-" in seeds:
            a, b = seeds.split("-", 1)
            seed_list = tuple(range(int(a), int(b) + 1))
        else:
            seed_list = tuple(int(s) for s in items(seeds))
    except ValueError:
        fail(f"--seeds: expected 'a-b' or a comma list of integers, got {seeds!r}")
    if not seed_list:
        fail("--seeds: no seed given")
    cats = items(categories) or (QUICK["categories"] if quick else tuple(graspable_categories()))
    meths = items(methods) or (QUICK["methods"] if quick else METHODS)
    regs = items(regions)
    known = graspable_categories()
    bad = [c for c in cats if c not in known]
    if bad:
        fail(f"--categories: not graspable library categories {bad}; graspable: {', '.join(known)}")
    bad = [m for m in meths if m not in METHODS] + [r for r in regs if r not in REGIONS]
    if bad or not regs:
        fail(f"--methods/--regions: unknown {bad or 'none given'}; methods {', '.join(METHODS)}, regions {', '.join(REGIONS)}")
    if quick:
        seed_list, top_k = QUICK["seeds"] if seeds == "0" else seed_list, min(top_k, QUICK["top_k"])
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    try:
        with Progress(*columns, console=err_console, transient=True) as bar:
            task = bar.add_task("grasp bench", total=len(cats) * len(seed_list) * len(regs))
            report = run_grasp_bench(cats, seed_list, meths, regs, top_k=top_k, workers=workers, true_mass=true_mass,
                                     progress=lambda done, total, what: bar.update(task, completed=done, description=what))
    except ZeroDexError as exc:
        fail(str(exc))
    machine = machine_info()
    if json_out:
        print_json(report_to_json(report, machine))
        return
    console.print(_table(report))
    for (method, region), names in _unheld(report).items():
        console.print(f"no holding grasp ({method}, {region}): {', '.join(names)}", highlight=False, markup=False)
    for note in report.notes:
        console.print(f"note: {note}", highlight=False, markup=False)
    console.print(machine_line(machine), highlight=False)
    masses = "the library's true masses" if true_mass else "masses estimated from the volume at 500 kg/m^3"
    console.print(f"{len(cats)} categories x {len(seed_list)} seed(s), top {report.top_k} validated by {report.workers} "
                  f"worker(s), {report.wall_s:.0f} s; {masses}; grounded regions from the simulated VLM", highlight=False)


def _unheld(report) -> dict[tuple[str, str], list[str]]:
    """Per method x region, the objects without a holding grasp: "basket s0 (axis +fx 5, squeeze 3)"."""
    out: dict[tuple[str, str], list[str]] = {}
    for o in report.outcomes:
        if o.success:
            continue
        why = o.error or ", ".join(f"{k} {n}" for k, n in sorted(o.failures.items(), key=lambda kv: -kv[1]))
        out.setdefault((o.method, o.region), []).append(f"{o.category} s{o.seed} ({why})")
    return out


def _table(report):
    from rich.table import Table

    from zerodex.bench.grasp import report_rows

    table = Table(title="grasp benchmark (rows with category 'all'; --json for every category)")
    cols = ("method", "region", "objects", "success", "validated", "in region", "pen. mm", "cand/s", "valid/s", "pass/s", "s/object")
    for c in cols:
        table.add_column(c)

    def f(v, fmt="{:.2f}"):
        return "-" if v is None else fmt.format(v)

    for r in report_rows(report):
        if r["category"] != "all":
            continue
        table.add_row(r["method"], r["region"], str(r["objects"]), f(r["success_frac"]), f(r["validated_frac"]),
                      f(r["contact_in_region_frac"]), f(r["penetration_mm_mean"], "{:.1f}"), f(r["candidates_per_s"], "{:.1f}"),
                      f(r["validated_per_s"]), f(r["passes_per_s"]), f(r["wall_s_per_object"], "{:.1f}"))
    return table
