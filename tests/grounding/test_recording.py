import numpy as np
import pytest

from tests.grounding.test_grounder import POINTS, OracleVLM, _capture, _known, _rig
from zerodex.grounding.grounder import Grounder, GrounderConfig
from zerodex.grounding.recording import write_rerun_recording


def test_rerun_recording_is_written_when_rerun_is_installed(tmp_path):
    pytest.importorskip("rerun")
    rig = _rig(3)
    result = Grounder(OracleVLM(rig, POINTS), GrounderConfig(refine=False)).ground_sync(_capture(rig), _known())
    path = write_rerun_recording(tmp_path / "recording.rrd", result, _capture(rig), _known())
    assert path is not None and path.stat().st_size > 10_000
    assert not list(tmp_path.glob(".*.tmp"))


def test_without_rerun_nothing_is_written(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_rerun(name, *args, **kwargs):
        if name == "rerun" or name.startswith("rerun."):
            raise ImportError("no rerun")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rerun)
    rig = _rig(3)
    result = Grounder(OracleVLM(rig, POINTS), GrounderConfig(refine=False, affordance="off")).ground_sync(_capture(rig), _known())
    assert write_rerun_recording(tmp_path / "r.rrd", result, _capture(rig), _known()) is None
    assert not (tmp_path / "r.rrd").exists()


@pytest.mark.parametrize("interruption", [KeyboardInterrupt, RuntimeError])
def test_an_interrupted_recording_leaves_no_temporary_file(tmp_path, monkeypatch, interruption):
    rr = pytest.importorskip("rerun")
    rig = _rig(3)
    result = Grounder(OracleVLM(rig, POINTS), GrounderConfig(refine=False, affordance="off")).ground_sync(_capture(rig), _known())
    (tmp_path / "recording.rrd").write_bytes(b"an earlier recording")

    def interrupted(*args, **kwargs):
        raise interruption("stopped while writing")

    monkeypatch.setattr(rr, "Image", interrupted)
    with pytest.raises(interruption):
        write_rerun_recording(tmp_path / "recording.rrd", result, _capture(rig), _known())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recording.rrd"]
    assert (tmp_path / "recording.rrd").read_bytes() == b"an earlier recording"
