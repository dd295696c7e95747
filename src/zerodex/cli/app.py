"""Root of the `zerodex` command line; user errors print one red line and exit with code 2."""

from __future__ import annotations

from typing import Any

import typer
from typer.core import TyperGroup

from zerodex.cli import actions as actions_cli
from zerodex.cli import bench, rig
from zerodex.cli import capture as capture_cli
from zerodex.cli import grasp as grasp_cli
from zerodex.cli import ground as ground_cli
from zerodex.cli import motion as motion_cli
from zerodex.cli import robot as robot_cli
from zerodex.cli import run as run_cli
from zerodex.cli import sim as sim_cli
from zerodex.cli import vlm as vlm_cli
from zerodex.cli.common import run_command_line


class _ZeroDexGroup(TyperGroup):
    """The root command: every error follows the rules of `zerodex.cli.common` (one red line,
    exit codes, a JSON error object under --json), whether run as the console script or by a test."""

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        return run_command_line(super().main, None if args is None else list(args), standalone_mode,
                                prog_name=prog_name, complete_var=complete_var, **extra)


app = typer.Typer(
    cls=_ZeroDexGroup,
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
app.add_typer(motion_cli.app, name="motion")
app.add_typer(grasp_cli.app, name="grasp")
app.add_typer(actions_cli.app, name="actions")
app.add_typer(robot_cli.app, name="robot")
app.command("ground")(ground_cli.ground)
app.command("demo")(ground_cli.demo)
app.command("capture")(capture_cli.capture)
app.command("run")(run_cli.run)


def main() -> None:
    """Entry point of the console script (errors: see `zerodex.cli.common`)."""
    app()
