"""`zerodex rig ...`: inspect and validate camera rig files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from zerodex.cli.common import console, print_json

app = typer.Typer(help="Camera rigs: validate and inspect calibration files.", no_args_is_help=True)


@app.command("check")
def check(
    path: Path = typer.Argument(..., help="Rig file: ZeroDex JSON, OpenCV FileStorage YAML/XML, or a COLMAP text model folder."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Validate a rig file and print a table of its cameras, or the first error found."""
    from zerodex.geometry.rig_io import load_rig, rig_to_dict

    rig = load_rig(path)
    if json_out:
        print_json({"path": str(path), "valid": True, **rig_to_dict(rig)})
        return
    table = Table(title=f"{path}: {len(rig)} camera(s)")
    for col in ("camera", "size", "fx", "fy", "cx", "cy", "dist", "centre (world, m)", "looks along (world)"):
        table.add_column(col)
    for cam in rig:
        table.add_row(
            cam.name,
            f"{cam.width}x{cam.height}",
            f"{cam.K[0, 0]:.1f}",
            f"{cam.K[1, 1]:.1f}",
            f"{cam.K[0, 2]:.1f}",
            f"{cam.K[1, 2]:.1f}",
            "none" if not cam.has_distortion else f"{cam.dist.size} coeff.",
            _vec(cam.center_world),
            _vec(cam.forward_world),
        )
    console.print(table)
    pairs = ", ".join(f"{p.left}+{p.right}" for p in rig.stereo_pairs) or "none"
    console.print(f"[green]valid[/]: {len(rig)} camera(s), stereo pairs: {pairs}")


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"
