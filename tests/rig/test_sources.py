"""Camera sources: OpenCV on a video file, RealSense through pyrealsense2's software device, the sources file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from zerodex.rig.driver_errors import CaptureSourceError
from zerodex.rig.sources import OpenCVSource, RealSenseSource, intrinsics_warnings, load_sources

from tests.rig.camera_doubles import SoftwareRealSense, make_rig, write_video


def test_opencv_source_reads_a_video_file_as_rgb(tmp_path):
    src = OpenCVSource("left", str(write_video(tmp_path / "left.avi", (200, 40, 10))))
    src.open()
    frame = src.read()
    src.close()
    assert frame.rgb.shape == (48, 64, 3) and frame.rgb.dtype == np.uint8 and frame.depth_m is None
    np.testing.assert_allclose(frame.rgb.reshape(-1, 3).mean(axis=0), (200, 40, 10), atol=6)  # RGB, not BGR


def test_opencv_source_that_cannot_open_names_the_camera(tmp_path):
    with pytest.raises(CaptureSourceError, match="camera 'left': OpenCV cannot open"):
        OpenCVSource("left", str(tmp_path / "missing.avi")).open()


def test_realsense_source_aligns_depth_to_colour_in_metres():
    pytest.importorskip("pyrealsense2")
    sw = SoftwareRealSense(f_color=60.0, f_depth=60.0, depth_mm=800)
    src = RealSenseSource("front", "000", 64, 48, frames=sw.frames, depth_scale_m=0.001)
    src.open()
    frame = src.read()
    assert frame.rgb.shape == (48, 64, 3) and tuple(frame.rgb[10, 10]) == (200, 30, 10)
    assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (48, 64)
    valid = frame.depth_m[frame.depth_m > 0]
    assert valid.size > 0.9 * frame.depth_m.size and np.allclose(valid, 0.8, atol=1e-4)
    assert frame.K[0, 0] == pytest.approx(60.0) and frame.device_t_s is not None
    assert intrinsics_warnings(make_rig(("front",))["front"], frame) == []


def test_realsense_intrinsics_that_differ_from_the_rig_warn():
    pytest.importorskip("pyrealsense2")
    sw = SoftwareRealSense(f_color=66.0)
    src = RealSenseSource("front", "000", 64, 48, frames=sw.frames)
    src.open()
    warnings = intrinsics_warnings(make_rig(("front",))["front"], src.read())
    assert len(warnings) == 2 and "fx is 66.0 px on the device and 60.0 px in the rig file" in warnings[0]


def test_sources_from_toml_and_from_rig_json(tmp_path):
    rig = make_rig(("left", "front"))
    toml = tmp_path / "sources.toml"
    toml.write_text('[cameras.left]\nkind = "opencv"\ndevice = 0\n[cameras.front]\nkind = "realsense"\nserial = "215122254321"\n')
    sources = load_sources(rig, toml)
    assert isinstance(sources["left"], OpenCVSource) and sources["left"].device == 0
    assert isinstance(sources["front"], RealSenseSource) and sources["front"].serial == "215122254321"
    rig_json = tmp_path / "rig.json"
    rig_json.write_text(json.dumps({"cameras": [{"name": "left", "source": {"kind": "opencv", "device": "/dev/video2"}},
                                                {"name": "front", "source": {"kind": "realsense", "serial": 7, "depth": False}}]}))
    sources = load_sources(rig, None, rig_json)
    assert sources["left"].device == "/dev/video2" and sources["front"].depth is False


@pytest.mark.parametrize("text,message", [
    ('[cameras.left]\nkind = "opencv"\ndevice = 0\n', "no source for camera(s) front"),
    ('[cameras.left]\nkind = "usb"\n[cameras.front]\nkind = "opencv"\ndevice = 1\n', "'kind' must be"),
    ('[cameras.left]\nkind = "opencv"\n[cameras.front]\nkind = "opencv"\ndevice = 1\n', "needs 'device'"),
    ('[cameras.back]\nkind = "opencv"\ndevice = 0\n', "the rig does not have: back"),
    ("[cameras\n", "not valid TOML"),
])
def test_bad_sources_files_name_the_problem(tmp_path, text, message):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(CaptureSourceError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_sources(make_rig(("left", "front")), path)
