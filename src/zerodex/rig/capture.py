"""One synchronised set of images from the real rig's cameras, as a `zerodex.capture.Capture`.

`grab_set` reads every source in its own thread, all released together by a barrier, and
records each frame's host time after its grab; the set's spread is the largest minus the
smallest of those times. Above `max_spread_s` (default 30 ms, one frame at 30 Hz) a warning is
raised to the caller (`CaptureSet.warnings`). `capture_rig` turns the set into a Capture (depth
where a camera gives it), checks each frame's size against the rig, and the device's intrinsics
against the rig file with a warning when they differ. `CAPTURE_META_FILE` records the timestamps
beside the capture (`save_rig_capture`).
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

from zerodex.atomic import write_json_atomic
from zerodex.capture import Capture, save_capture
from zerodex.geometry.rig import Rig
from zerodex.rig.driver_errors import CaptureSourceError
from zerodex.rig.sources import CameraSource, Frame, intrinsics_warnings

#: Default largest spread of a set's grab times before it warns (seconds).
MAX_SPREAD_S = 0.030
CAPTURE_META_FILE = "capture_meta.json"


@dataclass(frozen=True, eq=False)
class CaptureSet:
    """The frames of one grab, by camera; spread_s = max - min of their host times."""

    frames: dict[str, Frame]
    spread_s: float
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class RigCapture:
    """A capture with how it was taken: the set's per-camera times, spread and warnings."""

    capture: Capture
    frame_times_s: dict[str, float]
    device_times_s: dict[str, float | None]
    spread_s: float
    warnings: tuple[str, ...] = field(default_factory=tuple)

    def meta(self) -> dict[str, object]:
        t0 = min(self.frame_times_s.values())
        return {
            "format": "zerodex-capture-meta",
            "version": 1,
            "spread_s": self.spread_s,
            "frames": {n: {"t_s": t - t0, "device_t_s": self.device_times_s.get(n), "depth": n in self.capture.depth}
                       for n, t in self.frame_times_s.items()},
            "warnings": list(self.warnings),
        }


def grab_set(sources: dict[str, CameraSource], max_spread_s: float = MAX_SPREAD_S, timeout_s: float = 10.0) -> CaptureSet:
    """Read one frame from every (open) source at once; raises CaptureSourceError naming a
    camera that failed or did not answer within `timeout_s`."""
    names = list(sources)
    barrier = threading.Barrier(len(names))
    frames: dict[str, Frame] = {}
    errors: dict[str, BaseException] = {}

    def run(name: str) -> None:
        try:
            barrier.wait(timeout_s)
            frames[name] = sources[name].read()
        except BaseException as exc:  # reported below, naming the camera
            errors[name] = exc

    threads = [threading.Thread(target=run, args=(n,), daemon=True) for n in names]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout_s)
    late = [n for n, t in zip(names, threads) if t.is_alive()]
    if late:
        raise CaptureSourceError(f"camera(s) {', '.join(late)}: no frame within {timeout_s:g} s")
    if errors:
        name, exc = next(iter(errors.items()))
        if isinstance(exc, CaptureSourceError):
            raise exc
        raise CaptureSourceError(f"camera '{name}': reading failed: {type(exc).__name__}: {exc}") from None
    times = [f.t_s for f in frames.values()]
    spread = float(max(times) - min(times))
    warnings = ()
    if spread > max_spread_s:
        first = min(frames, key=lambda n: frames[n].t_s)
        last = max(frames, key=lambda n: frames[n].t_s)
        warnings = (f"the cameras' frames are {spread * 1e3:.1f} ms apart ({first} first, {last} last), more than "
                    f"{max_spread_s * 1e3:.0f} ms: a moving scene will not agree between views",)
    return CaptureSet({n: frames[n] for n in names}, spread, warnings)


def capture_rig(rig: Rig, sources: dict[str, CameraSource], instruction: str = "", max_spread_s: float = MAX_SPREAD_S,
                open_sources: bool = True) -> RigCapture:
    """Open (unless already open), grab one set, close, and build the Capture."""
    missing = [n for n in rig.names if n not in sources]
    if missing:
        raise CaptureSourceError(f"no source for camera(s) {', '.join(missing)}")
    opened: list[CameraSource] = []
    try:
        if open_sources:
            for name in rig.names:
                sources[name].open()
                opened.append(sources[name])
        grabbed = grab_set({n: sources[n] for n in rig.names}, max_spread_s)
    finally:
        for src in opened:
            src.close()
    warnings = list(grabbed.warnings)
    images, depth = {}, {}
    for cam in rig:
        frame = grabbed.frames[cam.name]
        h, w = frame.rgb.shape[:2]
        if (w, h) != (cam.width, cam.height):
            raise CaptureSourceError(f"camera '{cam.name}': the source gives {w}x{h} images, the rig file says "
                                     f"{cam.width}x{cam.height} (set the camera's resolution, or recalibrate)")
        warnings += intrinsics_warnings(cam, frame)
        images[cam.name] = frame.rgb
        if frame.depth_m is not None:
            depth[cam.name] = frame.depth_m
    capture = Capture(rig=rig, images=images, depth=depth, instruction=instruction, source="<rig capture>")
    return RigCapture(capture, {n: f.t_s for n, f in grabbed.frames.items()},
                      {n: f.device_t_s for n, f in grabbed.frames.items()}, grabbed.spread_s, tuple(warnings))


def save_rig_capture(result: RigCapture, directory: str | os.PathLike[str], remove_stale: bool = True) -> Path:
    """Write the capture (the pipeline's format) and its timestamps (`capture_meta.json`)."""
    root = save_capture(result.capture, directory, remove_stale=remove_stale)
    write_json_atomic(root / CAPTURE_META_FILE, result.meta())
    return root
