"""Camera sources of the real rig: OpenCV cameras (an index, a device path or a video file) and
Intel RealSense cameras through pyrealsense2 (per serial number, depth aligned to colour).

Which source each rig camera uses comes from a small TOML file (`load_sources`) or from a
`"source"` entry in each camera of rig.json (ignored by the rig reader):

    [cameras.left]              # a rig camera's name
    kind = "opencv"
    device = 0                  # an index, "/dev/video2", or a video file
    [cameras.front]
    kind = "realsense"
    serial = "215122254321"
    depth = true                # default true
    fps = 30                    # default 30

A source's `read()` returns one `Frame` (RGB, optional depth in metres, the host time right after
the frame was grabbed, the device's timestamp where it has one, and the intrinsics the device
reports, if any).
"""

from __future__ import annotations

import json
import os
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.geometry.rig import Rig
from zerodex.rig.driver_errors import CaptureSourceError

#: Intrinsics that differ from the rig file's by more than this (pixels, on fx, fy, cx or cy) warn.
INTRINSICS_WARN_PX = 2.0


@dataclass(frozen=True, eq=False)
class Frame:
    """One camera's image: rgb (H, W, 3) uint8, depth_m (H, W) float32 metres (0 invalid) or
    None, t_s host monotonic seconds right after the grab, device_t_s the camera's own clock
    (seconds) or None, K (3, 3) and dist (n,) as the device reports them, or None."""

    rgb: np.ndarray
    depth_m: np.ndarray | None
    t_s: float
    device_t_s: float | None = None
    K: np.ndarray | None = None
    dist: np.ndarray | None = None


class CameraSource(Protocol):
    name: str

    def open(self) -> None: ...
    def read(self) -> Frame: ...
    def close(self) -> None: ...


class OpenCVSource:
    """A camera OpenCV opens: an index (0), a device path (/dev/video2) or a video file.

    `read` grabs first (latching the frame, quick) and decodes after, so that grabs of several
    cameras started together land close in time."""

    def __init__(self, name: str, device: int | str, width: int | None = None, height: int | None = None) -> None:
        self.name, self.device, self.width, self.height = name, device, width, height
        self._cap: Any = None

    def open(self) -> None:
        import cv2

        self._cap = cv2.VideoCapture(self.device)
        if not self._cap.isOpened():
            raise CaptureSourceError(f"camera '{self.name}': OpenCV cannot open {self.device!r}")
        if self.width and self.height and not _is_file(self.device):
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)

    def read(self) -> Frame:
        if self._cap is None:
            raise CaptureSourceError(f"camera '{self.name}': not open")
        if not self._cap.grab():
            raise CaptureSourceError(f"camera '{self.name}': no frame from {self.device!r}")
        t = time.monotonic()
        ok, bgr = self._cap.retrieve()
        if not ok or bgr is None:
            raise CaptureSourceError(f"camera '{self.name}': cannot decode the frame from {self.device!r}")
        if bgr.ndim == 2:
            bgr = np.repeat(bgr[:, :, None], 3, axis=2)
        return Frame(np.ascontiguousarray(bgr[:, :, 2::-1]), None, t)

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class RealSenseSource:
    """An Intel RealSense camera by serial number: colour (RGB8), and depth aligned to colour.

    `frames`, when given, replaces the camera's pipeline: a callable returning one frameset (a
    software device's syncer in tests); `depth_scale_m` is then the depth unit."""

    def __init__(self, name: str, serial: str, width: int = 640, height: int = 480, fps: int = 30, depth: bool = True,
                 frames: Callable[[], Any] | None = None, depth_scale_m: float = 0.001, warmup_frames: int = 15,
                 timeout_ms: int = 2000) -> None:
        self.name, self.serial = name, str(serial)
        self.width, self.height, self.fps, self.depth = width, height, fps, depth
        self._frames, self.depth_scale_m = frames, depth_scale_m
        self.warmup_frames, self.timeout_ms = warmup_frames, timeout_ms
        self._pipeline: Any = None
        self._align: Any = None

    def open(self) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError as exc:
            raise CaptureSourceError(f"camera '{self.name}': pyrealsense2 does not import: {exc}") from None
        self._align = rs.align(rs.stream.color)
        if self._frames is not None:
            return
        pipeline, config = rs.pipeline(), rs.config()
        config.enable_device(self.serial)
        config.enable_stream(rs.stream.color, self.width, self.height, rs.format.rgb8, self.fps)
        if self.depth:
            config.enable_stream(rs.stream.depth, self.width, self.height, rs.format.z16, self.fps)
        try:
            profile = pipeline.start(config)
        except RuntimeError as exc:
            raise CaptureSourceError(f"camera '{self.name}': RealSense {self.serial}: cannot start: {exc}") from None
        if self.depth:
            self.depth_scale_m = float(profile.get_device().first_depth_sensor().get_depth_scale())
        self._pipeline = pipeline
        self._frames = lambda: pipeline.wait_for_frames(self.timeout_ms)
        for _ in range(self.warmup_frames):  # let auto exposure settle
            self._frames()

    def read(self) -> Frame:
        if self._frames is None:
            raise CaptureSourceError(f"camera '{self.name}': not open")
        try:
            frameset = self._frames()
        except RuntimeError as exc:
            raise CaptureSourceError(f"camera '{self.name}': RealSense {self.serial}: no frames: {exc}") from None
        t = time.monotonic()
        device_t = float(frameset.get_timestamp()) / 1000.0
        if self.depth:
            frameset = self._align.process(frameset)
        color = frameset.get_color_frame()
        if not color:
            raise CaptureSourceError(f"camera '{self.name}': RealSense {self.serial}: the frameset has no colour frame")
        rgb = np.array(np.asanyarray(color.get_data()), dtype=np.uint8, copy=True)
        intr = color.profile.as_video_stream_profile().get_intrinsics()
        K = np.array([[intr.fx, 0.0, intr.ppx], [0.0, intr.fy, intr.ppy], [0.0, 0.0, 1.0]])
        depth_m = None
        if self.depth:
            d = frameset.get_depth_frame()
            if not d:
                raise CaptureSourceError(f"camera '{self.name}': RealSense {self.serial}: the frameset has no depth frame")
            depth_m = np.asanyarray(d.get_data()).astype(np.float32) * np.float32(self.depth_scale_m)
        return Frame(rgb, depth_m, t, device_t, K, np.asarray(list(intr.coeffs), dtype=np.float64))

    def close(self) -> None:
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            finally:
                self._pipeline = None


def intrinsics_warnings(camera: Camera, frame: Frame, tolerance_px: float = INTRINSICS_WARN_PX) -> list[str]:
    """Lines naming each of fx, fy, cx, cy (and the image size) where the device's intrinsics
    differ from the rig file's; empty when the device reports none or they agree."""
    out = []
    h, w = frame.rgb.shape[:2]
    if (w, h) != (camera.width, camera.height):
        out.append(f"camera '{camera.name}': the device gives {w}x{h}, the rig file says {camera.width}x{camera.height}")
    if frame.K is None:
        return out
    for label, (r, c) in (("fx", (0, 0)), ("fy", (1, 1)), ("cx", (0, 2)), ("cy", (1, 2))):
        dev, rig = float(frame.K[r, c]), float(camera.K[r, c])
        if abs(dev - rig) > tolerance_px:
            out.append(f"camera '{camera.name}': {label} is {dev:.1f} px on the device and {rig:.1f} px in the rig file "
                       "(recalibrate, or check the resolution)")
    return out


def make_source(name: str, spec: dict[str, Any], camera: Camera | None = None, where: str = "sources") -> CameraSource:
    """A source from one camera's entry (see the module docstring)."""
    kind = spec.get("kind")
    w, h = (camera.width, camera.height) if camera is not None else (spec.get("width"), spec.get("height"))
    if kind == "opencv":
        device = spec.get("device")
        if not isinstance(device, (int, str)) or isinstance(device, bool) or device == "":
            raise CaptureSourceError(f"{where}: camera '{name}': an opencv source needs 'device' (an index, a device path or a file)")
        return OpenCVSource(name, device, w, h)
    if kind == "realsense":
        serial = spec.get("serial")
        if not isinstance(serial, (str, int)) or isinstance(serial, bool) or str(serial) == "":
            raise CaptureSourceError(f"{where}: camera '{name}': a realsense source needs 'serial'")
        return RealSenseSource(name, str(serial), int(w or 640), int(h or 480), int(spec.get("fps", 30)), bool(spec.get("depth", True)))
    raise CaptureSourceError(f"{where}: camera '{name}': 'kind' must be \"opencv\" or \"realsense\", got {kind!r}")


def load_sources(rig: Rig, sources_toml: str | os.PathLike[str] | None = None,
                 rig_json: str | os.PathLike[str] | None = None) -> dict[str, CameraSource]:
    """One source per rig camera, from the TOML file when given, else from rig.json's per-camera
    `"source"` entries; every rig camera must have one, and no unknown camera may be named."""
    if sources_toml is not None:
        path = Path(sources_toml)
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise CaptureSourceError(f"{path}: cannot read: {exc.strerror or exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise CaptureSourceError(f"{path}: not valid TOML: {exc}") from None
        entries = doc.get("cameras")
        where = str(path)
        if not isinstance(entries, dict):
            raise CaptureSourceError(f"{path}: needs a [cameras.<name>] table per camera")
    elif rig_json is not None:
        where = str(rig_json)
        try:
            doc = json.loads(Path(rig_json).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise CaptureSourceError(f"{rig_json}: cannot read: {exc}") from None
        entries = {c.get("name"): c["source"] for c in doc.get("cameras", []) if isinstance(c, dict) and "source" in c}
    else:
        raise CaptureSourceError("camera sources: give a sources TOML file or a rig.json with a 'source' per camera")
    unknown = sorted(set(entries) - set(rig.names))
    if unknown:
        raise CaptureSourceError(f"{where}: source(s) for camera(s) the rig does not have: {', '.join(map(str, unknown))}")
    missing = [n for n in rig.names if n not in entries]
    if missing:
        raise CaptureSourceError(f"{where}: no source for camera(s) {', '.join(missing)}")
    out = {}
    for name in rig.names:
        spec = entries[name]
        if not isinstance(spec, dict):
            raise CaptureSourceError(f"{where}: camera '{name}': the source must be a table")
        out[name] = make_source(name, spec, rig[name], where)
    return out


def _is_file(device: int | str) -> bool:
    return isinstance(device, str) and Path(device).is_file() and not device.startswith("/dev/")
