"""How query images are sent to a remote model: the resize policy and the encoding.

Policy (`ResizePolicy`): an image whose longest side exceeds `max_side_px` (default 1024) is
scaled down, aspect ratio kept, with area interpolation (OpenCV INTER_AREA); smaller images are never scaled up.
With `multiple_of` > 1 (28 for Qwen2.5-VL, whose processor snaps sizes to multiples of 28)
each side is then rounded to the nearest multiple, so the model sees exactly the image we sent
and its pixel coordinates refer to that size. Images are sent as PNG (lossless, zlib level 1:
fast, and within a few per cent of the best size on camera images), except encoded
inputs that already fit the policy, which are sent unchanged.

Coordinates: our [y, x] 0..1000 is normalized per axis, so it is the same on the image as sent
and as captured; only pixel conventions (Qwen2.5-VL) need the sent size, which `SentImage`
records and the coordinate adapter uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.vlm.errors import VLMQueryError
from zerodex.vlm.queries import QueryImage


@dataclass(frozen=True)
class ResizePolicy:
    """Longest side at most `max_side_px`; sides rounded to `multiple_of` (1: no rounding)."""

    max_side_px: int = 1024
    multiple_of: int = 1

    def __post_init__(self) -> None:
        if self.max_side_px < 16 or self.multiple_of < 1:
            raise VLMQueryError(f"ResizePolicy: max_side_px >= 16 and multiple_of >= 1 needed, got {self}")

    def size_for(self, width_px: int, height_px: int) -> tuple[int, int]:
        """(width, height) an image of the given size is sent at."""
        scale = min(1.0, self.max_side_px / max(width_px, height_px))
        w, h = width_px * scale, height_px * scale
        if self.multiple_of > 1:
            m = self.multiple_of
            w = max(m, round(w / m) * m)
            h = max(m, round(h / m) * m)
            while max(w, h) > max(self.max_side_px, m):  # rounding up must not break the cap
                if w >= h:
                    w -= m
                else:
                    h -= m
        return max(1, int(round(w))), max(1, int(round(h)))

    def describe(self) -> str:
        return f"longest side <= {self.max_side_px} px" + (f", sides multiples of {self.multiple_of}" if self.multiple_of > 1 else "")


@dataclass(frozen=True)
class SentImage:
    """An image as it goes over the wire."""

    view: str
    data: bytes
    mime_type: str
    width_px: int
    height_px: int
    source_width_px: int
    source_height_px: int


def prepare_image(image: QueryImage, policy: ResizePolicy) -> SentImage:
    """Resize and encode `image` following `policy`."""
    target = policy.size_for(image.width, image.height)
    if image.encoded is not None and target == (image.width, image.height):
        mime = _mime_of(image.encoded)
        if mime is not None:
            return SentImage(image.view, image.encoded, mime, image.width, image.height, image.width, image.height)
    import cv2

    rgb = np.asarray(image.to_rgb(), dtype=np.uint8)
    if target != (image.width, image.height):
        rgb = cv2.resize(rgb, target, interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise VLMQueryError(f"QueryImage '{image.view}': PNG encoding failed for a {target[0]}x{target[1]} image")
    return SentImage(image.view, buf.tobytes(), "image/png", target[0], target[1], image.width, image.height)


def _mime_of(data: bytes) -> str | None:
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return "image/png"
    if data.startswith(b"\xff\xd8"):
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return None
