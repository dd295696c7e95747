"""Contact sheets: several named images tiled into one, for a quick look at every view of a run."""

from __future__ import annotations

from typing import Mapping

import numpy as np
from PIL import Image, ImageDraw

BACKGROUND_RGB = (24, 24, 24)
TITLE_HEIGHT_PX = 28


def contact_sheet(
    images: Mapping[str, np.ndarray],
    columns: int = 3,
    max_width_px: int | None = None,
    title: str | None = None,
    captions: Mapping[str, str] | None = None,
) -> np.ndarray:
    """(H, W, 3) uint8 grid of (H, W, 3) uint8 RGB images in the given order, each captioned in its
    top-left corner (its name, or `captions[name]`); `title` adds a header line. The sheet is
    scaled down (never up) to at most `max_width_px` wide."""
    if not images:
        raise ValueError("a contact sheet needs at least one image")
    names = list(images)
    for name in names:
        img = np.asarray(images[name])
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise ValueError(f"contact sheet: image '{name}' must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
    cols = max(1, min(columns, len(names)))
    rows = (len(names) + cols - 1) // cols
    cell_w = max(images[n].shape[1] for n in names)
    cell_h = max(images[n].shape[0] for n in names)
    top = TITLE_HEIGHT_PX if title else 0
    sheet = Image.new("RGB", (cols * cell_w, top + rows * cell_h), BACKGROUND_RGB)
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((8, 8), title, fill=(235, 235, 235))
    for i, name in enumerate(names):
        x, y = (i % cols) * cell_w, top + (i // cols) * cell_h
        sheet.paste(Image.fromarray(np.ascontiguousarray(images[name])), (x, y))
        label = (captions or {}).get(name, name)
        box = draw.textbbox((x + 6, y + 4), label)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(0, 0, 0))
        draw.text((x + 6, y + 4), label, fill=(255, 255, 255))
    if max_width_px is not None and sheet.width > max_width_px:
        scale = max_width_px / sheet.width
        sheet = sheet.resize((max_width_px, max(1, round(sheet.height * scale))), Image.Resampling.LANCZOS)
    return np.asarray(sheet)
