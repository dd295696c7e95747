"""`zerodex rig ...`: validate rig files, print a calibration board, calibrate a rig from board
images, register the robot base in the world, and convert Kalibr / multical calibrations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from zerodex.cli.common import console, err_console, print_json, run_dir_option

app = typer.Typer(help="Camera rigs: validate, calibrate, register the robot, convert calibration files.", no_args_is_help=True)

#: Format names `zerodex rig convert` takes.
FORMATS = ("zerodex", "kalibr", "multical")


@app.command("check")
def check(
    path: Path = typer.Argument(..., help="Rig file: ZeroDex JSON, OpenCV FileStorage YAML/XML, a COLMAP text model folder, Kalibr camchain.yaml or multical calibration.json."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Validate a rig file and print a table of its cameras, or the first error found."""
    from zerodex.geometry.rig_io import rig_to_dict

    rig = _load_any(path)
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


@app.command("board")
def board_picture(
    board: Path = typer.Option(..., "--board", help="Board file (TOML: squares_x, squares_y, square_m, marker_m, dictionary)."),
    out: Path = typer.Option(..., "--out", help="PNG to write."),
    dpi: float = typer.Option(300.0, "--dpi", min=50.0, max=2400.0, help="Print resolution, dots per inch."),
    json_out: bool = typer.Option(False, "--json"),
) -> None:
    """Write the board as a PNG to print at 100 % scale (the squares come out `square_m` wide)."""
    from zerodex.capture import save_png
    from zerodex.rig.board import CharucoTarget, load_board

    target = CharucoTarget.from_spec(load_board(board))
    px_per_m = dpi / 0.0254
    img = target.image(px_per_m)
    save_png(out, np.repeat(img[:, :, None], 3, axis=2))
    w_mm, h_mm = (1000 * img.shape[1] / px_per_m, 1000 * img.shape[0] / px_per_m)
    if json_out:
        print_json({"path": str(out), "width_px": img.shape[1], "height_px": img.shape[0], "width_mm": w_mm, "height_mm": h_mm, "dpi": dpi})
        return
    console.print(f"board {target.spec.squares_x}x{target.spec.squares_y}, {img.shape[1]}x{img.shape[0]} px at {dpi:g} dpi = "
                  f"{w_mm:.1f} x {h_mm:.1f} mm; print at 100 % and measure one square (should be {1000 * target.spec.square_m:g} mm)")
    console.print(str(out))


@app.command("calibrate")
def calibrate(
    images: Path = typer.Option(..., "--images", help="Folder of board images: DIR/<camera>/<frame>.png, or DIR/<frame>/images/<camera>.png."),
    board: Path = typer.Option(..., "--board", help="Board file (TOML), with the [world] placement of the board that defines the world frame."),
    out: Path = typer.Option(..., "--out", help="The calibrated rig file to write (ZeroDex JSON)."),
    run_dir: str | None = typer.Option(None, "--run-dir", help="Folder for the report and pictures (default runs/rig-calibrate)."),
    world_frame: str | None = typer.Option(None, "--world-frame", help="Frame whose board placement sets the world (default: the board file's [world] image, else 'world', else the first)."),
    distortion: str = typer.Option("radtan", "--distortion", help="Distortion coefficients to estimate: none, radial (k1 k2), radtan (k1 k2 p1 p2), full (k1 k2 p1 p2 k3)."),
    intrinsics_from: Path | None = typer.Option(None, "--intrinsics", help="A rig file whose cameras' intrinsics are the start (and, with --fix-intrinsics, kept)."),
    fix_intrinsics: bool = typer.Option(False, "--fix-intrinsics", help="Refine only the poses in the bundle adjustment."),
    stereo: list[str] = typer.Option([], "--stereo", help="A stereo pair LEFT,RIGHT to record in the rig (repeatable)."),
    force: bool = typer.Option(False, "--force", help="Write the report into a non-empty folder zerodex did not write."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Calibrate every camera (intrinsics and extrinsics in one world frame) from ChArUco board images."""
    from zerodex.errors import ZeroDexError
    from zerodex.geometry.rig import StereoPair
    from zerodex.geometry.rig_io import save_rig
    from zerodex.rig.board import load_board
    from zerodex.rig.calibrate import calibrate_rig, load_calibration_images, read_image
    from zerodex.rig.calibration_report import write_calibration_report
    from zerodex.run_folder import RunFolder

    if distortion not in ("none", "radial", "radtan", "full"):
        raise ZeroDexError(f"--distortion: unknown model {distortion!r} (none, radial, radtan, full)")
    pairs = []
    for text in stereo:
        parts = text.split(",")
        if len(parts) != 2 or not all(parts):
            raise ZeroDexError(f"--stereo: expected LEFT,RIGHT, got {text!r}")
        pairs.append(StereoPair(parts[0], parts[1]))
    spec = load_board(board)
    paths = load_calibration_images(images)
    loaded = {cam: {f: read_image(p) for f, p in frames.items()} for cam, frames in paths.items()}
    initial = None
    if intrinsics_from is not None:
        start = _load_any(intrinsics_from)
        initial = {c.name: c for c in start if c.name in loaded}
    if not json_out:
        err_console.print(f"{sum(len(v) for v in loaded.values())} image(s) of {len(loaded)} camera(s): detecting and calibrating ...")
    result = calibrate_rig(loaded, spec, world_frame, distortion, not fix_intrinsics, tuple(pairs), initial)  # type: ignore[arg-type]
    folder = run_dir_option(run_dir, Path("runs") / "rig-calibrate")
    with RunFolder.open(folder, "rig calibrate", force=force, option="--run-dir"):
        write_calibration_report(result, loaded, folder)
        save_rig(result.rig, folder / "rig.json")
    save_rig(result.rig, out)
    if json_out:
        print_json({"rig": str(out), "run_dir": str(folder), **_json_safe(result.summary())})
        return
    table = Table(title=f"calibration: RMS {result.rms_px:.3f} px, world frame = board placement '{result.world_frame}'")
    for col in ("camera", "images", "with board", "corners", "intrinsics RMS px", "RMS px", "fx", "fy", "centre (world, m)"):
        table.add_column(col)
    for c in result.cameras:
        cam = result.rig[c.camera]
        table.add_row(c.camera, str(c.images), str(c.images_detected), str(c.corners), f"{c.intrinsics_rms_px:.3f}", f"{c.rms_px:.3f}",
                      f"{cam.K[0, 0]:.1f}", f"{cam.K[1, 1]:.1f}", _vec(cam.center_world))
    console.print(table)
    console.print(f"[green]wrote[/] {out}; report and detection pictures in {folder}")
    console.print(str(folder))


@app.command("register")
def register(
    rig_path: Path = typer.Option(..., "--rig", help="The calibrated rig."),
    board: Path = typer.Option(..., "--board", help="Board file (TOML) of the board on the hand."),
    images: Path = typer.Option(..., "--images", help="Board images at each arm pose: DIR/<camera>/<pose>.png or DIR/<pose>/images/<camera>.png."),
    joints: Path = typer.Option(..., "--joints", help="JSON: arm pose name -> 7 joint angles (radians), the same names as the images."),
    out: Path = typer.Option(..., "--out", help="Registration to write (JSON: T_world_base, T_flange_board, RMS)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Register the robot base in the world frame from a board on the hand seen at several arm poses."""
    from zerodex.atomic import write_json_atomic
    from zerodex.rig.board import CharucoTarget, load_board
    from zerodex.rig.calibrate import load_calibration_images, read_image
    from zerodex.rig.errors import RigCalibrationError
    from zerodex.rig.hand_eye import register_robot

    rig = _load_any(rig_path)
    target = CharucoTarget.from_spec(load_board(board))
    try:
        q_doc = json.loads(joints.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RigCalibrationError(f"{joints}: cannot read the joint angles: {exc}") from None
    if not isinstance(q_doc, dict):
        raise RigCalibrationError(f"{joints}: expected an object of pose name -> 7 joint angles")
    q_arm = {}
    for name, q in q_doc.items():
        arr = np.asarray(q, dtype=np.float64) if isinstance(q, list) and all(isinstance(v, (int, float)) for v in q) else None
        if arr is None or arr.shape != (7,) or not np.all(np.isfinite(arr)):
            raise RigCalibrationError(f"{joints}: pose '{name}': expected 7 finite joint angles (radians), got {q!r:.80}")
        q_arm[name] = arr
    paths = load_calibration_images(images)
    detections: dict[str, dict] = {}
    for cam, frames in paths.items():
        if cam not in rig:
            raise RigCalibrationError(f"{images}: camera '{cam}' is not in the rig {rig_path} (cameras: {', '.join(rig.names)})")
        for pose, p in frames.items():
            det = target.detect(read_image(p))
            if det is not None:
                detections.setdefault(pose, {})[cam] = det
    missing = sorted(set(detections) - set(q_arm))
    if missing:
        raise RigCalibrationError(f"{joints}: no joint angles for pose(s) {', '.join(missing)}")
    reg = register_robot(rig, target, q_arm, detections)
    write_json_atomic(out, reg.to_dict())
    if json_out:
        print_json({"path": str(out), **reg.to_dict()})
        return
    yaw = np.degrees(np.arctan2(reg.T_world_base[1, 0], reg.T_world_base[0, 0]))
    console.print(f"robot base in the world: position {_vec(reg.T_world_base[:3, 3])} m, yaw {yaw:+.2f} deg; "
                  f"{len(reg.poses_used)} arm pose(s), {reg.corners} corners, RMS {reg.rms_px:.3f} px")
    console.print(str(out))


@app.command("convert")
def convert(
    source: Path = typer.Argument(..., help="Rig file to read (any `rig check` reads)."),
    dest: Path = typer.Argument(..., help="File to write."),
    to: str | None = typer.Option(None, "--to", help="zerodex, kalibr or multical (default: from the name: camchain*.yaml -> kalibr, calibration.json -> multical, else zerodex)."),
    json_out: bool = typer.Option(False, "--json"),
) -> None:
    """Convert a calibration between ZeroDex rig.json, Kalibr camchain.yaml and multical calibration.json."""
    from zerodex.errors import ZeroDexError
    from zerodex.geometry.rig_io import save_rig
    from zerodex.rig.formats import save_kalibr, save_multical

    fmt = to or _format_of(dest)
    if fmt not in FORMATS:
        raise ZeroDexError(f"--to: unknown format {fmt!r} ({', '.join(FORMATS)})")
    rig = _load_any(source)
    {"zerodex": save_rig, "kalibr": save_kalibr, "multical": save_multical}[fmt](rig, dest)
    if json_out:
        print_json({"source": str(source), "dest": str(dest), "format": fmt, "cameras": list(rig.names)})
        return
    console.print(f"{len(rig)} camera(s) written as {fmt}")
    console.print(str(dest))


def _format_of(path: Path) -> str:
    name = path.name.lower()
    if name.endswith((".yaml", ".yml")) and "camchain" in name:
        return "kalibr"
    if name == "calibration.json":
        return "multical"
    return "zerodex"


def _load_any(path: Path):
    """A rig from any supported file: Kalibr camchain and multical calibration by their content,
    the rest through geometry.rig_io."""
    from zerodex.geometry.rig_io import load_rig
    from zerodex.rig.formats import load_kalibr, load_multical

    if path.is_file() and path.suffix.lower() in (".yaml", ".yml"):
        head = path.read_text(encoding="utf-8", errors="replace")[:4000]
        if not head.lstrip().startswith("%YAML") and "cam0:" in head:
            return load_kalibr(path)
    if path.is_file() and path.suffix.lower() == ".json":
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            doc = None
        if isinstance(doc, dict) and "camera_poses" in doc and "format" not in doc:
            return load_multical(path)
    return load_rig(path)


def _json_safe(obj):
    from zerodex.cli.common import json_safe

    return json_safe(obj)


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"
