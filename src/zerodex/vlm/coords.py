"""Per-model coordinate adapters: each model's native point and box format -> our [y, x] 0..1000.

This is the one place where other coordinate conventions exist (DESIGN.md). An adapter knows
how to tell its model the convention (one sentence for the prompt) and how to turn the model's
numbers back into ours, given the size of the image AS SENT (after the backend's resize):

    name         model family          point sent back          box sent back
    "yx1000"     Gemini (native), ours [y, x] in 0..1000         [y1, x1, y2, x2] in 0..1000
    "qwen2.5-vl" Qwen2.5-VL            [x, y] absolute pixels   [x1, y1, x2, y2] absolute pixels
    "qwen3-vl"   Qwen3-VL              [x, y] in 0..1000        [x1, y1, x2, y2] in 0..1000
    "molmo"      Molmo                 [x, y] in percent 0..100 [x1, y1, x2, y2] in percent

Pixels follow our image convention: pixel column u covers [u - 0.5, u + 0.5], so x_1000 =
(u + 0.5) / W * 1000 (as `zerodex.geometry.vlm_coords`). Values that land within
`CLAMP_TOLERANCE` outside 0..1000 after conversion are clamped (models often say 1000.4 or
W for the right edge); values further out are left alone so that validation rejects them.
Only the keys "point" (2 numbers) and "box_2d" (4 numbers) of an answer's JSON are converted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from zerodex.vlm.errors import VLMConfigError

#: How far outside 0..1000 (in 0..1000 units) a converted value may be and still be clamped.
CLAMP_TOLERANCE = 10.0


@dataclass(frozen=True)
class CoordinateAdapter:
    """How one model family writes points and boxes (see the module table)."""

    name: str
    x_first: bool
    unit: str  # "1000", "pixels" or "percent"

    @property
    def native(self) -> bool:
        """True when the model already speaks our [y, x] 0..1000."""
        return not self.x_first and self.unit == "1000"

    def convention(self, width_px: int, height_px: int) -> str:
        """The sentence telling the model how to write coordinates on a width x height image."""
        if self.native:
            return (
                "Coordinates: a point is [y, x], y the row and x the column, both normalized to 0..1000 over the "
                "image ([0, 0] is the top-left corner, [1000, 1000] the bottom-right corner); a box is "
                "[y1, x1, y2, x2] in the same units with y1 <= y2 and x1 <= x2."
            )
        if self.unit == "pixels":
            return (
                f"Coordinates: a point is [x, y] in absolute pixels of the image as you see it ({width_px} pixels wide, "
                f"{height_px} pixels high; [0, 0] is the top-left corner); a box is [x1, y1, x2, y2] in the same pixels "
                "with x1 <= x2 and y1 <= y2."
            )
        if self.unit == "percent":
            return (
                "Coordinates: a point is [x, y], x the horizontal and y the vertical position, each as a percentage "
                "0..100 of the image width and height ([0, 0] is the top-left corner); a box is [x1, y1, x2, y2] in "
                "the same percentages."
            )
        return (
            "Coordinates: a point is [x, y], x the column and y the row, both normalized to 0..1000 over the image "
            "([0, 0] is the top-left corner, [1000, 1000] the bottom-right corner); a box is [x1, y1, x2, y2] in "
            "the same units."
        )

    def point_to_yx1000(self, point: list[float], width_px: int, height_px: int) -> list[float]:
        """One native point -> [y, x] in 0..1000 (clamped within the tolerance)."""
        a, b = float(point[0]), float(point[1])
        x, y = (a, b) if self.x_first else (b, a)
        return [_clamp(self._scale(y, height_px)), _clamp(self._scale(x, width_px))]

    def yx1000_to_point(self, yx_1000: list[float], width_px: int, height_px: int) -> list[float]:
        """[y, x] in 0..1000 -> one point in this model's native convention (inverse of point_to_yx1000)."""
        y, x = (self._unscale(float(yx_1000[0]), height_px), self._unscale(float(yx_1000[1]), width_px))
        return [x, y] if self.x_first else [y, x]

    def _unscale(self, value_1000: float, size_px: int) -> float:
        if self.unit == "pixels":
            return value_1000 / 1000.0 * size_px - 0.5
        if self.unit == "percent":
            return value_1000 / 10.0
        return value_1000

    def box_to_yx1000(self, box: list[float], width_px: int, height_px: int) -> list[float]:
        """One native box -> [y1, x1, y2, x2] in 0..1000 (corners sorted, clamped within tolerance)."""
        p1 = self.point_to_yx1000([box[0], box[1]], width_px, height_px)
        p2 = self.point_to_yx1000([box[2], box[3]], width_px, height_px)
        return [min(p1[0], p2[0]), min(p1[1], p2[1]), max(p1[0], p2[0]), max(p1[1], p2[1])]

    def _scale(self, value: float, size_px: int) -> float:
        if self.unit == "pixels":
            return (value + 0.5) / size_px * 1000.0
        if self.unit == "percent":
            return value * 10.0
        return value


ADAPTERS: dict[str, CoordinateAdapter] = {
    "yx1000": CoordinateAdapter("yx1000", x_first=False, unit="1000"),
    "qwen2.5-vl": CoordinateAdapter("qwen2.5-vl", x_first=True, unit="pixels"),
    "qwen3-vl": CoordinateAdapter("qwen3-vl", x_first=True, unit="1000"),
    "molmo": CoordinateAdapter("molmo", x_first=True, unit="percent"),
}


def get_adapter(name: str) -> CoordinateAdapter:
    """The adapter called `name`; `VLMConfigError` listing the known ones otherwise."""
    try:
        return ADAPTERS[name]
    except KeyError:
        raise VLMConfigError(f"unknown coordinate adapter {name!r}; known: {sorted(ADAPTERS)}") from None


def adapter_for_model(model: str) -> str:
    """Guess the adapter from a model identifier (e.g. 'Qwen/Qwen2.5-VL-7B-Instruct' -> 'qwen2.5-vl');
    'yx1000' when nothing matches."""
    m = model.lower().replace("_", ".")
    if "qwen2.5-vl" in m or "qwen2.5vl" in m:
        return "qwen2.5-vl"
    if "qwen3-vl" in m or "qwen3vl" in m:
        return "qwen3-vl"
    if "molmo" in m:
        return "molmo"
    return "yx1000"


def convert_answer_coords(data: Any, adapter: CoordinateAdapter, width_px: int, height_px: int) -> Any:
    """A copy of an answer's JSON with every "point" and "box_2d" converted to 0..1000 [y, x].

    Entries that are not lists of numbers of the right length are left alone (validation reports
    them). For the native adapter only the clamping applies.
    """
    if isinstance(data, list):
        return [convert_answer_coords(d, adapter, width_px, height_px) for d in data]
    if not isinstance(data, dict):
        return data
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key == "point" and _numbers(value, 2):
            out[key] = adapter.point_to_yx1000(value, width_px, height_px)
        elif key == "box_2d" and _numbers(value, 4):
            out[key] = adapter.box_to_yx1000(value, width_px, height_px)
        else:
            out[key] = convert_answer_coords(value, adapter, width_px, height_px)
    return out


def _numbers(value: Any, n: int) -> bool:
    return (
        isinstance(value, list)
        and len(value) == n
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    )


def _clamp(v: float) -> float:
    if -CLAMP_TOLERANCE <= v < 0.0:
        return 0.0
    if 1000.0 < v <= 1000.0 + CLAMP_TOLERANCE:
        return 1000.0
    return v
