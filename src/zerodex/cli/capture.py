"""`zerodex capture --rig rig.json --out DIR`: one synchronised set of images from the real cameras.

Each rig camera's source (an OpenCV camera or video file, or a RealSense by serial number) comes
from --sources (a TOML file) or from a "source" entry per camera in rig.json; see
`zerodex.rig.sources`. The capture is written in the pipeline's format (rig.json, images/,
depth/ where a camera has it) with capture_meta.json: each frame's time and the set's spread.
"""

from __future__ import annotations

from pathlib import Path

import typer

from zerodex.cli.common import console, err_console, print_json, run_dir_option


def capture(
    rig_path: Path = typer.Option(..., "--rig", help="The rig's calibration (rig.json), with a 'source' per camera unless --sources is given."),
    out: str | None = typer.Option(None, "--out", help="Capture directory to write (default runs/capture)."),
    sources_path: Path | None = typer.Option(None, "--sources", help="TOML file naming each camera's source ([cameras.<name>] kind = ...)."),
    instruction: str = typer.Option("", "--instruction", help="The instruction to store with the capture."),
    max_spread_ms: float = typer.Option(30.0, "--max-spread-ms", help="Warn when the frames are further apart in time than this."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty folder another command wrote."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a summary."),
) -> None:
    """Grab one image per rig camera (depth where it has it), as close in time as the cameras allow."""
    from zerodex.geometry.rig_io import load_rig
    from zerodex.rig.capture import capture_rig, save_rig_capture
    from zerodex.rig.sources import load_sources
    from zerodex.run_folder import RunFolder

    rig = load_rig(rig_path)
    sources = load_sources(rig, sources_path, None if sources_path else rig_path)
    folder = run_dir_option(out, Path("runs") / "capture")
    result = capture_rig(rig, sources, instruction, max_spread_ms / 1e3)
    with RunFolder.open(folder, "capture", force=force):
        save_rig_capture(result, folder, remove_stale=False)
    meta = result.meta()
    if json_out:
        print_json({"capture_dir": str(folder), "cameras": list(rig.names), "depth": sorted(result.capture.depth), **meta})
        return
    for line in result.warnings:
        err_console.print(f"[yellow]warning:[/] {line}", highlight=False)
    console.print(f"captured {len(rig)} camera(s) ({len(result.capture.depth)} with depth), frames {result.spread_s * 1e3:.1f} ms apart",
                  markup=False)
    console.print(str(folder), markup=False)
