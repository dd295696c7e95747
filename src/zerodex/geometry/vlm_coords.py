"""Conversion between image pixels (u, v) and the VLM boundary's [y, x] in 0..1000."""

from __future__ import annotations

import numpy as np

from zerodex.geometry.errors import GeometryError

VLM_SCALE = 1000.0


def pixels_to_yx_1000(uv_px: np.ndarray, width: int, height: int) -> np.ndarray:
    """(N, 2) pixel (column, row) -> (N, 2) [y, x] normalized to 0..1000.

    Pixel centres follow OpenCV: pixel (0, 0) covers [-0.5, 0.5]^2, so the image spans
    -0.5..W-0.5 in u. VLM 0 is the left/top edge of the image, 1000 the right/bottom edge.
    """
    uv = np.asarray(uv_px, dtype=np.float64)
    _check_size(width, height)
    y = (uv[..., 1] + 0.5) / height * VLM_SCALE
    x = (uv[..., 0] + 0.5) / width * VLM_SCALE
    return np.stack([y, x], axis=-1)


def yx_1000_to_pixels(yx_1000: np.ndarray, width: int, height: int) -> np.ndarray:
    """(N, 2) [y, x] in 0..1000 -> (N, 2) pixel (column, row); inverse of `pixels_to_yx_1000`."""
    yx = np.asarray(yx_1000, dtype=np.float64)
    _check_size(width, height)
    u = yx[..., 1] / VLM_SCALE * width - 0.5
    v = yx[..., 0] / VLM_SCALE * height - 0.5
    return np.stack([u, v], axis=-1)


def _check_size(width: int, height: int) -> None:
    if width <= 0 or height <= 0:
        raise GeometryError(f"image size must be positive, got {width}x{height}")
