"""`zerodex capture --rig rig.json --out DIR`: one synchronised set of images from the real cameras.

Each rig camera's source (an OpenCV camera or video file, or a RealSense by serial number) comes
from --sources (a TOML file) or from a "source" entry per camera in rig.json; see
`zerodex.rig.sources`. The capture is written in the pipeline's format (rig.json, images/,
depth/ where a camera has it) with capture_meta.json: each frame's time and the set's spread.
With --objects (a folder holding objects/objects.json and the meshes, a marker per movable
object) the known objects' poses are estimated on the capture (ArUco markers, or an external
service with --estimator URL) and written with it (objects/), so that `zerodex ground` reads them.
"""

from __future__ import annotations

from pathlib import Path

import typer

from zerodex.cli.common import console, err_console, json_safe, print_json, run_dir_option


def capture(
    rig_path: Path = typer.Option(..., "--rig", help="The rig's calibration (rig.json), with a 'source' per camera unless --sources is given."),
    out: str | None = typer.Option(None, "--out", help="Capture directory to write (default runs/capture)."),
    sources_path: Path | None = typer.Option(None, "--sources", help="TOML file naming each camera's source ([cameras.<name>] kind = ...)."),
    instruction: str = typer.Option("", "--instruction", help="The instruction to store with the capture."),
    max_spread_ms: float = typer.Option(30.0, "--max-spread-ms", help="Warn when the frames are further apart in time than this."),
    objects: Path | None = typer.Option(None, "--objects", help="Folder with objects/objects.json (the known objects, a marker per movable one): their poses are estimated and saved with the capture."),
    estimator: str = typer.Option("aruco", "--estimator", help="Pose estimator for --objects: aruco, or the URL of a FoundationPose-style service."),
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
    catalog = load_objects(objects) if objects is not None else ()
    pose_estimator = make_estimator(estimator) if catalog else None
    result = capture_rig(rig, sources, instruction, max_spread_ms / 1e3)
    estimate = pose_estimator.estimate(result.capture, catalog) if pose_estimator is not None else None
    with RunFolder.open(folder, "capture", force=force):
        save_rig_capture(result, folder, remove_stale=False)
        if estimate is not None:
            from zerodex.known_objects import save_known_objects

            save_known_objects(estimate.objects, folder)
    meta = result.meta()
    poses = None if estimate is None else {"found": [o.name for o in estimate.objects], "missing": list(estimate.missing),
                                           "detail": json_safe(estimate.detail)}
    if json_out:
        print_json({"capture_dir": str(folder), "cameras": list(rig.names), "depth": sorted(result.capture.depth), **meta,
                    **({"objects": poses} if poses is not None else {})})
        return
    for line in result.warnings:
        err_console.print(f"[yellow]warning:[/] {line}", highlight=False)
    if estimate is not None:
        for name in estimate.missing:
            why = estimate.detail.get(name, {}).get("why", "")
            err_console.print(f"warning: object '{name}' not found: {why}", style="yellow", markup=False, highlight=False)
        console.print(f"objects: {', '.join(o.name for o in estimate.objects) or 'none'} located"
                      + (f"; missing: {', '.join(estimate.missing)}" if estimate.missing else ""), markup=False)
    console.print(f"captured {len(rig)} camera(s) ({len(result.capture.depth)} with depth), frames {result.spread_s * 1e3:.1f} ms apart",
                  markup=False)
    console.print(str(folder), markup=False)


def load_objects(folder: Path):
    """The catalogue of known objects (with their markers) of `folder`/objects/objects.json; the
    folder itself may be the objects/ folder."""
    from zerodex.known_objects import OBJECTS_DIR, OBJECTS_FILE
    from zerodex.rig.driver_errors import PoseEstimationError
    from zerodex.rig.pose_estimation import load_catalog

    root = Path(folder)
    if not (root / OBJECTS_DIR / OBJECTS_FILE).is_file() and (root / OBJECTS_FILE).is_file() and root.name == OBJECTS_DIR:
        root = root.parent
    if not (root / OBJECTS_DIR / OBJECTS_FILE).is_file():
        raise PoseEstimationError(f"--objects {folder}: no {OBJECTS_DIR}/{OBJECTS_FILE} in it (the known objects' file, "
                                  "as a capture folder holds it)")
    catalog = load_catalog(root)
    if not catalog:
        raise PoseEstimationError(f"--objects {folder}: {OBJECTS_DIR}/{OBJECTS_FILE} lists no object")
    return catalog


def make_estimator(name: str):
    """`aruco` or an http(s) URL of a FoundationPose-style service."""
    from zerodex.rig.driver_errors import PoseEstimationError
    from zerodex.rig.pose_estimation import ArucoPoseEstimator, HttpPoseEstimator

    if name == "aruco":
        return ArucoPoseEstimator()
    if name.startswith(("http://", "https://")):
        return HttpPoseEstimator(name)
    raise PoseEstimationError(f"--estimator {name!r}: give aruco or the URL of a pose service (http://HOST:PORT/...)")
