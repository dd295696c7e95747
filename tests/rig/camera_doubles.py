"""Camera test doubles: tiny video files (cv2.VideoWriter) and a pyrealsense2 software device
with colour and depth sensors whose frames go through a syncer, as a real camera's do.

The software device emulates the frameset path (syncer, align to colour, intrinsics on the
profile, depth units); it cannot emulate a camera's USB timing, auto exposure or real depth noise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.geometry.rig import Rig

W, H = 64, 48


def make_rig(names=("left", "right", "front"), f_px: float = 60.0) -> Rig:
    K = np.array([[f_px, 0, W / 2], [0, f_px, H / 2], [0, 0, 1.0]])
    cams = []
    for i, name in enumerate(names):
        T = np.eye(4)
        T[:3, 3] = [0.1 * i, 0.0, 0.0]
        cams.append(Camera(name, K, W, H, T))
    return Rig(tuple(cams))


def write_video(path: Path, rgb: tuple[int, int, int], frames: int = 5) -> Path:
    """A short MJPG video of one flat colour (BGR on disk, RGB given)."""
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    assert writer.isOpened()
    img = np.zeros((H, W, 3), np.uint8)
    img[:] = rgb[::-1]
    for _ in range(frames):
        writer.write(img)
    writer.release()
    return path


class SoftwareRealSense:
    """A pyrealsense2 software device: colour (RGB8) and depth (Z16) sensors into a syncer."""

    def __init__(self, f_color: float = 60.0, f_depth: float = 60.0, depth_mm: int = 800, color=(200, 30, 10),
                 depth_units_m: float = 0.001) -> None:
        import pyrealsense2 as rs

        self.rs = rs
        self.depth_units_m = depth_units_m
        self.dev = rs.software_device()
        self.ds = self.dev.add_sensor("Depth")
        self.cs = self.dev.add_sensor("Color")
        self.ds.add_read_only_option(rs.option.depth_units, depth_units_m)
        self.dp = self.ds.add_video_stream(self._stream(rs.stream.depth, 0, 2, rs.format.z16, f_depth))
        self.cp = self.cs.add_video_stream(self._stream(rs.stream.color, 1, 3, rs.format.rgb8, f_color))
        ext = rs.extrinsics()
        ext.rotation = [1, 0, 0, 0, 1, 0, 0, 0, 1]
        ext.translation = [0, 0, 0]
        self.dp.register_extrinsics_to(self.cp, ext)
        self.dev.create_matcher(rs.matchers.default)
        self.syncer = rs.syncer()
        self.ds.open(self.dp)
        self.cs.open(self.cp)
        self.ds.start(self.syncer)
        self.cs.start(self.syncer)
        self.depth = np.full((H, W), depth_mm, np.uint16)
        self.color = np.zeros((H, W, 3), np.uint8)
        self.color[:] = color
        self.k = 0

    def _stream(self, kind, uid, bpp, fmt, f):
        rs = self.rs
        intr = rs.intrinsics()
        intr.width, intr.height, intr.fx, intr.fy, intr.ppx, intr.ppy = W, H, f, f, W / 2, H / 2
        intr.model = rs.distortion.none
        intr.coeffs = [0.0] * 5
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid, vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = kind, 0, uid, W, H, 30, bpp, fmt
        vs.intrinsics = intr
        return vs

    def frames(self):
        """Push depth and colour frames with the same timestamp until the syncer gives a matched
        pair (its first output may hold one frame alone, as a camera's first frameset can)."""
        for _ in range(5):
            fs = self._push_pair()
            if fs.size() == 2:
                return fs
        raise AssertionError("the software device gave no matched frameset")

    def _push_pair(self):
        rs = self.rs
        for sensor, profile, pixels, bpp in ((self.ds, self.dp, self.depth, 2), (self.cs, self.cp, self.color, 3)):
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = pixels, bpp, bpp * W
            f.timestamp, f.domain, f.frame_number = self.k * 33.0, rs.timestamp_domain.hardware_clock, self.k
            f.profile = profile.as_video_stream_profile()
            if bpp == 2:
                f.depth_units = self.depth_units_m
            sensor.on_video_frame(f)
        self.k += 1
        return self.syncer.wait_for_frames(2000)
