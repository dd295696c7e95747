"""Root of the `zerodex` command line; user errors print one red line and exit with code 2."""

from __future__ import annotations

import typer

from zerodex.cli import bench, rig
from zerodex.cli import ground as ground_cli
from zerodex.cli import sim as sim_cli
from zerodex.cli import vlm as vlm_cli
from zerodex.cli.common import fail
from zerodex.errors import ZeroDexError

app = typer.Typer(
    name="zerodex",
    help=(
        "ZeroDex: zero-shot dexterous manipulation from a VLM's answers on calibrated multi-view images.\n\n"
        "Results produced with the simulated VLM are labelled as such: it is a seeded noise model of a VLM."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(rig.app, name="rig")
app.add_typer(bench.app, name="bench")
app.add_typer(vlm_cli.app, name="vlm")
app.add_typer(sim_cli.app, name="sim")
app.command("ground")(ground_cli.ground)
app.command("demo")(ground_cli.demo)


def main() -> None:
    """Entry point of the console script."""
    try:
        app()
    except ZeroDexError as exc:
        fail(str(exc))
