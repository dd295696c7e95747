"""Coordinate adapters: each model family's native points and boxes -> our [y, x] 0..1000."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zerodex.vlm.coords import (
    ADAPTERS,
    adapter_for_model,
    convert_answer_coords,
    get_adapter,
)
from zerodex.vlm.errors import VLMConfigError

W, H = 448, 336

# adapter, native point, expected [y, x] 0..1000
POINTS = [
    ("yx1000", [250.0, 750.0], [250.0, 750.0]),
    ("qwen2.5-vl", [335.5, 83.5], [(83.5 + 0.5) / H * 1000, (335.5 + 0.5) / W * 1000]),  # [x, y] pixels of 448x336
    ("qwen2.5-vl", [-0.5, -0.5], [0.0, 0.0]),
    ("qwen3-vl", [750.0, 250.0], [250.0, 750.0]),
    ("molmo", [75.0, 25.0], [250.0, 750.0]),
    ("yx1000", [1004.0, -3.0], [1000.0, 0.0]),  # within tolerance: clamped
    ("yx1000", [1100.0, 5.0], [1100.0, 5.0]),  # far outside: left for validation to reject
]


@pytest.mark.parametrize("name,native,expected", POINTS)
def test_point_conversion(name, native, expected):
    got = get_adapter(name).point_to_yx1000(native, W, H)
    assert got == pytest.approx(expected)


def test_qwen25_pixel_centre_maps_to_500():
    assert get_adapter("qwen2.5-vl").point_to_yx1000([W / 2 - 0.5, H / 2 - 0.5], W, H) == pytest.approx([500.0, 500.0])


@pytest.mark.parametrize(
    "name,box,expected",
    [
        ("yx1000", [100, 200, 300, 400], [100, 200, 300, 400]),
        ("qwen3-vl", [200, 100, 400, 300], [100, 200, 300, 400]),
        ("molmo", [20, 10, 40, 30], [100, 200, 300, 400]),
        ("qwen3-vl", [400, 300, 200, 100], [100, 200, 300, 400]),  # corners given swapped: sorted
    ],
)
def test_box_conversion(name, box, expected):
    assert get_adapter(name).box_to_yx1000(box, W, H) == pytest.approx(expected)


def test_convert_answer_coords_touches_only_points_and_boxes():
    data = {"points": [{"name": "a", "point": [75, 25]}, {"name": "b", "point": None}], "box_2d": [20, 10, 40, 30], "other": [1, 2]}
    out = convert_answer_coords(data, ADAPTERS["molmo"], W, H)
    assert out["points"][0]["point"] == [250.0, 750.0]
    assert out["points"][1]["point"] is None
    assert out["box_2d"] == [100.0, 200.0, 300.0, 400.0]
    assert out["other"] == [1, 2]
    assert data["points"][0]["point"] == [75, 25]  # input untouched


def test_adapter_guess_from_model_names():
    assert adapter_for_model("Qwen/Qwen2.5-VL-7B-Instruct") == "qwen2.5-vl"
    assert adapter_for_model("qwen2_5-vl-72b") == "qwen2.5-vl"
    assert adapter_for_model("Qwen/Qwen3-VL-8B-Instruct") == "qwen3-vl"
    assert adapter_for_model("allenai/Molmo-7B-D-0924") == "molmo"
    assert adapter_for_model("gpt-4o") == "yx1000"
    with pytest.raises(VLMConfigError, match="known"):
        get_adapter("florence")


@settings(max_examples=40)
@given(
    name=st.sampled_from(sorted(ADAPTERS)),
    yx=st.tuples(st.floats(0, 1000), st.floats(0, 1000)),
    size=st.tuples(st.integers(16, 2048), st.integers(16, 2048)),
)
def test_inverse_conversion_round_trips(name, yx, size):
    adapter = get_adapter(name)
    native = adapter.yx1000_to_point(list(yx), *size)
    assert adapter.point_to_yx1000(native, *size) == pytest.approx(list(yx), abs=1e-6)
