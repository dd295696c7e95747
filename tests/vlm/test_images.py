"""Resize policy and encoding of the images sent to remote models."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from tests.vlm.helpers import image
from zerodex.vlm.errors import VLMQueryError
from zerodex.vlm.images import ResizePolicy, prepare_image
from zerodex.vlm.queries import QueryImage


@pytest.mark.parametrize(
    "size,policy,expected",
    [
        ((640, 480), ResizePolicy(), (640, 480)),  # never upscaled
        ((2048, 1536), ResizePolicy(), (1024, 768)),
        ((1536, 2048), ResizePolicy(max_side_px=512), (384, 512)),
        ((640, 480), ResizePolicy(multiple_of=28), (644, 476)),
        ((2048, 1536), ResizePolicy(multiple_of=28), (1008, 756)),
    ],
)
def test_resize_policy_sizes(size, policy, expected):
    assert policy.size_for(*size) == expected


def test_prepare_image_resizes_and_encodes_png():
    sent = prepare_image(image(w=200, h=100), ResizePolicy(max_side_px=50))
    assert (sent.width_px, sent.height_px, sent.source_width_px) == (50, 25, 200)
    assert sent.mime_type == "image/png"
    with Image.open(io.BytesIO(sent.data)) as img:
        assert img.size == (50, 25)


def test_prepare_image_sends_small_encoded_images_unchanged():
    buf = io.BytesIO()
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(buf, format="JPEG")
    sent = prepare_image(QueryImage("c", encoded=buf.getvalue()), ResizePolicy())
    assert sent.data == buf.getvalue() and sent.mime_type == "image/jpeg"


def test_pixels_round_trip_losslessly():
    img = image(w=40, h=30)
    sent = prepare_image(img, ResizePolicy())
    with Image.open(io.BytesIO(sent.data)) as back:
        assert np.array_equal(np.asarray(back), img.pixels)


def test_bad_policy_is_rejected():
    with pytest.raises(VLMQueryError):
        ResizePolicy(max_side_px=2)
