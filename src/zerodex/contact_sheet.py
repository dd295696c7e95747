"""Contact sheets: several labelled images tiled into one, for a quick look at every view of a run."""

from __future__ import annotations

import math
from typing import Mapping

import cv2
import numpy as np


def contact_sheet(
    images: Mapping[str, np.ndarray],
    columns: int | None = None,
    tile_width_px: int = 480,
    title: str | None = None,
    background_rgb: tuple[int, int, int] = (24, 24, 24),
) -> np.ndarray:
    """Tile named (H, W, 3) uint8 RGB images, each resized to `tile_width_px` wide and captioned.

    Returns one (H', W', 3) uint8 RGB image; `title`, when given, is a header line across the top.
    """
    if not images:
        raise ValueError("contact sheet needs at least one image")
    names = list(images)
    cols = columns or min(3, len(names))
    rows = math.ceil(len(names) / cols)
    tiles = []
    for name in names:
        img = np.asarray(images[name])
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise ValueError(f"contact sheet: image '{name}' must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
        scale = tile_width_px / img.shape[1]
        tile = cv2.resize(img, (tile_width_px, max(1, int(round(img.shape[0] * scale)))), interpolation=cv2.INTER_AREA)
        tiles.append((name, tile))
    tile_h = max(t.shape[0] for _, t in tiles)
    caption_h = 26
    header_h = 34 if title else 0
    sheet = np.full((header_h + rows * (tile_h + caption_h), cols * tile_width_px, 3), background_rgb, np.uint8)
    if title:
        cv2.putText(sheet, title, (10, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (235, 235, 235), 1, cv2.LINE_AA)
    for i, (name, tile) in enumerate(tiles):
        r, c = divmod(i, cols)
        y0 = header_h + r * (tile_h + caption_h)
        x0 = c * tile_width_px
        sheet[y0 + caption_h : y0 + caption_h + tile.shape[0], x0 : x0 + tile_width_px] = tile
        cv2.putText(sheet, name, (x0 + 8, y0 + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (235, 235, 235), 1, cv2.LINE_AA)
    return sheet


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3) uint8 RGB image."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("PNG encoding failed")
    return buf.tobytes()
