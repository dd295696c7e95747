import numpy as np
import pytest

from zerodex.execution.errors import ExecutionError
from zerodex.execution.stage_store import StageStore


def test_saved_stages_load_back_in_order(tmp_path):
    store = StageStore(tmp_path)
    store.save("capture", {"images": np.arange(3)}, {"views": ["a"]})
    store.save("grounding", ("result", 2), {"mode": "pick"})
    assert store.completed() == ("capture", "grounding")
    assert np.array_equal(store.load("capture")["images"], np.arange(3))
    assert store.summary("grounding") == {"stage": "grounding", "mode": "pick"}


def test_a_gap_ends_the_completed_sequence(tmp_path):
    store = StageStore(tmp_path)
    store.save("capture", 1, {})
    store.save("trajectory", 3, {})  # grounding missing
    assert store.completed() == ("capture",)


def test_a_failure_is_recorded_but_not_complete_and_clear_forgets_later_stages(tmp_path):
    store = StageStore(tmp_path)
    store.save("capture", 1, {})
    store.save("grounding", 2, {})
    path = store.save_failure("trajectory", {"reason": "no_trajectory"})
    assert path.name == "02_trajectory.failed.json" and store.completed() == ("capture", "grounding")
    store.clear_from("grounding")
    assert store.completed() == ("capture",) and not path.exists()


def test_broken_records_raise_naming_the_file(tmp_path):
    store = StageStore(tmp_path)
    store.save("capture", 1, {})
    (tmp_path / "stages" / "00_capture.pkl").write_bytes(b"not a pickle")
    with pytest.raises(ExecutionError, match="00_capture.pkl"):
        store.load("capture")
    with pytest.raises(ExecutionError, match="not recorded"):
        store.load("motion")
    with pytest.raises(ExecutionError, match="unknown stage"):
        store.save("lunch", 1, {})


def test_values_holding_read_only_mappings_round_trip(tmp_path):
    from types import MappingProxyType

    store = StageStore(tmp_path)
    store.save("capture", {"poses": MappingProxyType({"mug": 1})}, {})
    assert dict(store.load("capture")["poses"]) == {"mug": 1}
