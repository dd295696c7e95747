"""One synchronised set from several sources: threads, timestamps, spread warning, depth, the saved capture."""

from __future__ import annotations

import json

import numpy as np
import pytest

from zerodex.capture import load_capture
from zerodex.rig.capture import CAPTURE_META_FILE, capture_rig, grab_set, save_rig_capture
from zerodex.rig.driver_errors import CaptureSourceError
from zerodex.rig.sources import Frame, OpenCVSource, RealSenseSource

from tests.rig.camera_doubles import SoftwareRealSense, make_rig, write_video


class StubSource:
    """A source whose frames carry a given host time (no sleeping), or that fails."""

    def __init__(self, name, t_s, fail=False, size=(48, 64)):
        self.name, self.t_s, self.fail, self.size = name, t_s, fail, size
        self.opened = self.closed = 0

    def open(self):
        self.opened += 1

    def read(self):
        if self.fail:
            raise OSError("unplugged")
        return Frame(np.zeros((*self.size, 3), np.uint8), None, self.t_s)

    def close(self):
        self.closed += 1


def test_spread_is_max_minus_min_and_warns_above_the_limit():
    sources = {"a": StubSource("a", 10.000), "b": StubSource("b", 10.012), "c": StubSource("c", 10.045)}
    s = grab_set(sources, max_spread_s=0.030)
    assert s.spread_s == pytest.approx(0.045)
    assert len(s.warnings) == 1 and "45.0 ms apart (a first, c last)" in s.warnings[0]
    assert grab_set(sources, max_spread_s=0.050).warnings == ()


def test_a_failing_camera_is_named_and_every_source_is_closed():
    rig = make_rig(("a", "b"))
    sources = {"a": StubSource("a", 1.0), "b": StubSource("b", 1.0, fail=True)}
    with pytest.raises(CaptureSourceError, match="camera 'b': reading failed: OSError: unplugged"):
        capture_rig(rig, sources)
    assert all(s.opened == 1 and s.closed == 1 for s in sources.values())


def test_a_frame_of_the_wrong_size_is_refused():
    rig = make_rig(("a",))
    with pytest.raises(CaptureSourceError, match="gives 32x24 images, the rig file says 64x48"):
        capture_rig(rig, {"a": StubSource("a", 1.0, size=(24, 32))})


def test_video_and_realsense_sources_make_a_capture_the_pipeline_reads(tmp_path):
    pytest.importorskip("pyrealsense2")
    rig = make_rig(("left", "right", "front"))
    sw = SoftwareRealSense(depth_mm=650)
    sources = {
        "left": OpenCVSource("left", str(write_video(tmp_path / "l.avi", (250, 0, 0)))),
        "right": OpenCVSource("right", str(write_video(tmp_path / "r.avi", (0, 250, 0)))),
        "front": RealSenseSource("front", "000", 64, 48, frames=sw.frames),
    }
    result = capture_rig(rig, sources, instruction="pick up the cup", max_spread_s=5.0)
    assert set(result.frame_times_s) == {"left", "right", "front"} and result.spread_s >= 0
    assert result.device_times_s["front"] is not None and result.device_times_s["left"] is None
    out = save_rig_capture(result, tmp_path / "cap")
    cap = load_capture(out)
    assert cap.instruction == "pick up the cup" and set(cap.depth) == {"front"}
    assert cap.images["left"].reshape(-1, 3).mean(axis=0)[0] > 240 and cap.images["right"].reshape(-1, 3).mean(axis=0)[1] > 240
    d = cap.depth["front"]
    assert np.allclose(d[d > 0], 0.65, atol=1e-4)
    meta = json.loads((out / CAPTURE_META_FILE).read_text())
    assert meta["spread_s"] == pytest.approx(result.spread_s) and meta["frames"]["front"]["depth"] is True
