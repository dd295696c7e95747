"""`zerodex bench ...`: benchmarks that print a table, or one JSON object with --json."""

from __future__ import annotations

import typer

app = typer.Typer(help="Benchmarks: each prints a table (or one JSON object with --json) and the machine it ran on.", no_args_is_help=True)
