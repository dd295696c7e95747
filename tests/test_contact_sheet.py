import numpy as np
import pytest

from zerodex.contact_sheet import TITLE_HEIGHT_PX, contact_sheet


def test_tiles_images_in_order_with_a_title_row():
    imgs = {"a": np.full((40, 60, 3), 10, np.uint8), "b": np.full((40, 60, 3), 200, np.uint8), "c": np.full((40, 60, 3), 90, np.uint8)}
    sheet = contact_sheet(imgs, columns=2, title="run")
    assert sheet.shape == (TITLE_HEIGHT_PX + 80, 120, 3)
    assert sheet[TITLE_HEIGHT_PX + 30, 90, 0] == 200 and sheet[TITLE_HEIGHT_PX + 70, 50, 0] == 90


def test_scales_down_to_the_maximum_width():
    sheet = contact_sheet({"a": np.zeros((100, 400, 3), np.uint8)}, max_width_px=200)
    assert sheet.shape == (50, 200, 3)


def test_rejects_non_rgb_images():
    with pytest.raises(ValueError, match="image 'x'"):
        contact_sheet({"x": np.zeros((4, 4), np.uint8)})
