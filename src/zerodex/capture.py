"""Captures: one moment seen by a calibrated rig, as files shared by real rigs and the simulator.

A capture directory holds `rig.json`, `images/<camera>.png` (8-bit RGB), optional
`depth/<camera>.npy` (float32 metres, 0 or NaN invalid), `instruction.txt`, and for simulated
captures `scene.json` (ground truth, scenario, seed). docs/capture-format.md describes it.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from zerodex.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic
from zerodex.errors import ZeroDexError
from zerodex.geometry.errors import RigError
from zerodex.geometry.rig import Rig

RIG_FILE = "rig.json"
IMAGES_DIR = "images"
DEPTH_DIR = "depth"
INSTRUCTION_FILE = "instruction.txt"
SCENE_FILE = "scene.json"
#: Depths at or beyond this are refused: no tabletop depth sensor measures them, and a value this
#: large is a unit mistake (millimetres) or a sentinel rather than a distance.
MAX_DEPTH_M = 100.0


class CaptureError(ZeroDexError):
    """A capture is malformed; the message names the directory or file, the camera and what is wrong."""


@dataclass(frozen=True, eq=False)
class Capture:
    """Images (and optional depth) of every camera of `rig`, with the instruction and optional ground truth.

    images: camera name -> (H, W, 3) uint8 RGB, one per rig camera, sized as the rig says.
    depth: camera name -> (H, W) float32 metres, 0 or NaN where invalid; any subset of the cameras.
    scene: JSON-able ground-truth document of a simulated capture (None for real rigs).
    """

    rig: Rig
    images: dict[str, np.ndarray]
    depth: dict[str, np.ndarray] = field(default_factory=dict)
    instruction: str = ""
    scene: dict[str, Any] | None = None
    source: str = "<memory>"

    def __post_init__(self) -> None:
        where = self.source
        if not isinstance(self.rig, Rig):
            raise CaptureError(f"{where}: rig must be a geometry.Rig, got {type(self.rig).__name__}")
        images = dict(self.images)
        depth = dict(self.depth or {})
        for name in images:
            if name not in self.rig:
                raise CaptureError(f"{where}: image for camera '{name}', which the rig does not have (rig: {', '.join(self.rig.names)})")
        for name in depth:
            if name not in self.rig:
                raise CaptureError(f"{where}: depth for camera '{name}', which the rig does not have (rig: {', '.join(self.rig.names)})")
        checked_images: dict[str, np.ndarray] = {}
        checked_depth: dict[str, np.ndarray] = {}
        for cam in self.rig:
            if cam.name not in images:
                raise CaptureError(f"{where}: missing image for camera '{cam.name}'")
            checked_images[cam.name] = _check_image(images[cam.name], cam.width, cam.height, f"{where}: camera '{cam.name}': image")
            if cam.name in depth:
                checked_depth[cam.name] = _check_depth(depth[cam.name], cam.width, cam.height, f"{where}: camera '{cam.name}': depth")
        if not isinstance(self.instruction, str):
            raise CaptureError(f"{where}: instruction must be a string, got {type(self.instruction).__name__}")
        if self.scene is not None and not isinstance(self.scene, dict):
            raise CaptureError(f"{where}: scene must be a dict (the scene.json document), got {type(self.scene).__name__}")
        object.__setattr__(self, "images", checked_images)
        object.__setattr__(self, "depth", checked_depth)

    @property
    def camera_names(self) -> tuple[str, ...]:
        return self.rig.names

    def has_depth(self, camera: str) -> bool:
        return camera in self.depth

    def subset(self, names: list[str] | tuple[str, ...]) -> "Capture":
        """The capture seen by `names` only (in that order): their cameras, images and depth maps.

        Instruction, scene document and source are kept. An unknown or repeated name raises
        CaptureError naming it; no name at all is refused too.
        """
        chosen = tuple(names)
        if not chosen:
            raise CaptureError(f"{self.source}: a subset of a capture needs at least one camera")
        unknown = [n for n in chosen if n not in self.rig]
        if unknown:
            raise CaptureError(f"{self.source}: unknown camera(s) {', '.join(map(repr, unknown))} (rig: {', '.join(self.rig.names)})")
        twice = sorted({n for n in chosen if chosen.count(n) > 1})
        if twice:
            raise CaptureError(f"{self.source}: camera(s) {', '.join(map(repr, twice))} named more than once")
        return Capture(
            rig=self.rig.subset(chosen),
            images={n: self.images[n] for n in chosen},
            depth={n: self.depth[n] for n in chosen if n in self.depth},
            instruction=self.instruction,
            scene=self.scene,
            source=self.source,
        )


def save_capture(capture: Capture, directory: str | os.PathLike[str], remove_stale: bool = True) -> Path:
    """Write `capture` under `directory` (created if needed); every file is written atomically.

    Images and depth maps of cameras that are no longer in the rig are removed (unless
    `remove_stale` is false: the commands, which delete only files they listed as their own in a
    run marker, see `zerodex.run_folder`), so the directory describes exactly this capture.
    Returns the directory.
    """
    from zerodex.geometry.rig_io import save_rig

    root = Path(directory)
    root.mkdir(parents=True, exist_ok=True)
    save_rig(capture.rig, root / RIG_FILE)
    for name, rgb in capture.images.items():
        buf = io.BytesIO()
        Image.fromarray(rgb, mode="RGB").save(buf, format="PNG", compress_level=1)
        write_bytes_atomic(root / IMAGES_DIR / f"{name}.png", buf.getvalue())
    for name, depth_m in capture.depth.items():
        buf = io.BytesIO()
        np.save(buf, np.ascontiguousarray(depth_m, dtype=np.float32), allow_pickle=False)
        write_bytes_atomic(root / DEPTH_DIR / f"{name}.npy", buf.getvalue())
    if remove_stale:
        _remove_stale(root / IMAGES_DIR, ".png", set(capture.images))
        _remove_stale(root / DEPTH_DIR, ".npy", set(capture.depth))
    write_text_atomic(root / INSTRUCTION_FILE, capture.instruction.rstrip("\n") + "\n")
    scene_path = root / SCENE_FILE
    if capture.scene is not None:
        try:
            write_json_atomic(scene_path, capture.scene)
        except (TypeError, ValueError) as exc:
            raise CaptureError(f"{scene_path}: scene document is not plain JSON: {exc}") from None
    elif scene_path.exists() and remove_stale:
        scene_path.unlink()
    return root


def load_capture(directory: str | os.PathLike[str]) -> Capture:
    """Read a capture directory; errors name the file and the camera."""
    from zerodex.geometry.rig_io import load_rig_json

    root = Path(directory)
    if not root.is_dir():
        raise CaptureError(f"{root}: not a capture directory (no such folder)")
    _reject_incomplete(root)
    rig_path = root / RIG_FILE
    if not os.path.lexists(rig_path):  # a FIFO, folder or symlink loop there is named by the rig reader
        raise CaptureError(f"{root}: missing {RIG_FILE}")
    try:
        rig = load_rig_json(rig_path)
    except RigError as exc:
        raise CaptureError(str(exc)) from None
    images: dict[str, np.ndarray] = {}
    depth: dict[str, np.ndarray] = {}
    for cam in rig:
        img_path = root / IMAGES_DIR / f"{cam.name}.png"
        if not img_path.is_file():
            raise CaptureError(f"{img_path}: missing image for camera '{cam.name}'")
        images[cam.name] = _read_png(img_path, cam.name)
        _check_image(images[cam.name], cam.width, cam.height, f"{img_path}: camera '{cam.name}'")
        depth_path = root / DEPTH_DIR / f"{cam.name}.npy"
        if depth_path.is_file():
            try:
                arr = np.load(depth_path, allow_pickle=False)
            except (ValueError, OSError) as exc:
                raise CaptureError(f"{depth_path}: camera '{cam.name}': not a readable .npy array: {exc}") from None
            depth[cam.name] = _check_depth(arr, cam.width, cam.height, f"{depth_path}: camera '{cam.name}'")
    _reject_unknown(root / IMAGES_DIR, ".png", rig, "image")
    _reject_unknown(root / DEPTH_DIR, ".npy", rig, "depth map")
    instr_path = root / INSTRUCTION_FILE
    instruction = _read_text(instr_path).strip() if instr_path.is_file() else ""
    scene = None
    scene_path = root / SCENE_FILE
    if scene_path.is_file():
        try:
            scene = json.loads(_read_text(scene_path))
        except json.JSONDecodeError as exc:
            raise CaptureError(f"{scene_path}: not valid JSON: {exc}") from None
        if not isinstance(scene, dict):
            raise CaptureError(f"{scene_path}: top level must be a JSON object, got {type(scene).__name__}")
    return Capture(rig=rig, images=images, depth=depth, instruction=instruction, scene=scene, source=str(root))


def contact_sheet(capture: Capture, columns: int = 3, max_width_px: int | None = None) -> np.ndarray:
    """(H, W, 3) uint8 grid of every camera's image in rig order, each captioned with its name
    (and "+depth" where the capture has depth). max_width_px: scale down to at most this width."""
    from zerodex.contact_sheet import contact_sheet as tile

    names = list(capture.rig.names)
    captions = {n: n + (" +depth" if n in capture.depth else "") for n in names}
    return tile({n: capture.images[n] for n in names}, columns=columns, max_width_px=max_width_px, captions=captions)


def png_bytes(rgb: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image encoded as PNG at zlib level 3 (PIL's `optimize=True` took 3-4 s
    per contact sheet here for files about an eighth smaller: not worth it for run pictures)."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), mode="RGB").save(buf, format="PNG", compress_level=3)
    return buf.getvalue()


def save_png(path: str | os.PathLike[str], rgb: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as PNG, atomically."""
    return write_bytes_atomic(path, png_bytes(rgb))


# ---------------------------------------------------------------------------- private
def _check_image(img: Any, width: int, height: int, where: str) -> np.ndarray:
    arr = np.asarray(img)
    if arr.dtype != np.uint8:
        raise CaptureError(f"{where}: dtype must be uint8 (8-bit RGB), got {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise CaptureError(f"{where}: must be H x W x 3 RGB, got shape {arr.shape}")
    if arr.shape[:2] != (height, width):
        raise CaptureError(
            f"{where}: size {arr.shape[1]}x{arr.shape[0]} does not match the rig's {width}x{height}"
        )
    out = np.ascontiguousarray(arr).copy()
    out.setflags(write=False)
    return out


def _check_depth(depth: Any, width: int, height: int, where: str) -> np.ndarray:
    arr = np.asarray(depth)
    if not np.issubdtype(arr.dtype, np.floating):
        raise CaptureError(f"{where}: dtype must be float32 metres, got {arr.dtype}")
    if arr.ndim != 2:
        raise CaptureError(f"{where}: must be H x W, got shape {arr.shape}")
    if arr.shape != (height, width):
        raise CaptureError(f"{where}: size {arr.shape[1]}x{arr.shape[0]} does not match the rig's {width}x{height}")
    out = arr.astype(np.float32, copy=True)
    with np.errstate(invalid="ignore"):
        bad = np.isinf(out) | (out < 0)
    if np.any(bad):
        value = float(out[bad].flat[0])
        raise CaptureError(f"{where}: {int(bad.sum())} pixel(s) negative or infinite (e.g. {value}); use 0 or NaN for invalid")
    with np.errstate(invalid="ignore"):
        far = out >= MAX_DEPTH_M
    if np.any(far):
        row, col = (int(i[0]) for i in np.nonzero(far))
        raise CaptureError(
            f"{where}: {int(far.sum())} pixel(s) at or beyond {MAX_DEPTH_M:g} m (e.g. {float(out[row, col]):g} m at row {row}, "
            f"column {col}); depth is in metres, use 0 or NaN for invalid"
        )
    out.setflags(write=False)
    return out


def _read_png(path: Path, camera: str) -> np.ndarray:
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode in ("I;16", "I;16B", "I", "F") or im.mode.startswith("I;"):
                raise CaptureError(f"{path}: camera '{camera}': image is {im.mode} (not 8-bit); save 8-bit RGB PNGs")
            # Pillow opens 16-bit RGB(A) PNGs as 8-bit RGB(A) without a word: read the bit depth
            # from the IHDR chunk (byte 24 of the file, after the signature).
            with open(path, "rb") as handle:
                head = handle.read(25)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and len(head) == 25 and head[24] == 16:
                raise CaptureError(f"{path}: camera '{camera}': image has 16 bits per channel (not 8-bit); save 8-bit RGB PNGs")
            if im.mode != "RGB":
                im = im.convert("RGB")
            return np.asarray(im, dtype=np.uint8)
    except CaptureError:
        raise
    except (OSError, ValueError) as exc:
        raise CaptureError(f"{path}: camera '{camera}': cannot read image: {exc}") from None


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise CaptureError(f"{path}: not UTF-8 text: {exc}") from None
    except OSError as exc:
        raise CaptureError(f"{path}: cannot read: {exc}") from None


def _remove_stale(folder: Path, suffix: str, keep: set[str]) -> None:
    if not folder.is_dir():
        return
    for p in folder.iterdir():
        if p.suffix == suffix and p.stem not in keep:
            p.unlink()


def _reject_incomplete(root: Path) -> None:
    """A capture whose writer did not finish (its run marker says incomplete) must not load."""
    from zerodex.run_folder import RunFolderError, incomplete_reason

    try:
        reason = incomplete_reason(root)
    except RunFolderError as exc:
        raise CaptureError(str(exc)) from None
    if reason is not None:
        raise CaptureError(f"{root}: incomplete capture: {reason}")


def _reject_unknown(folder: Path, suffix: str, rig: Rig, what: str) -> None:
    if not folder.is_dir():
        return
    for p in sorted(folder.iterdir()):
        if p.suffix == suffix and p.stem not in rig:
            raise CaptureError(f"{p}: {what} for camera '{p.stem}', which {RIG_FILE} does not have (rig: {', '.join(rig.names)})")
