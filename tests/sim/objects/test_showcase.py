"""Tests of the library contact sheet: every category appears in the rendered grid."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from zerodex.sim.objects import list_categories
from zerodex.sim.objects.showcase import render_showcase, showcase_spec


def test_showcase_holds_one_fixed_object_per_category():
    model = showcase_spec().compile()
    names = {model.body(i).name for i in range(1, model.nbody)}
    assert names == {f"{c}_0" for c in list_categories()}
    assert model.njnt == 0


def test_showcase_render_shows_objects_over_the_floor():
    img = render_showcase(width=320, height=240, categories=["mug", "basket", "stove"])
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    floor_like = np.abs(img.astype(int) - np.median(img.reshape(-1, 3), axis=0)).sum(axis=2) < 40
    assert 0.01 < 1.0 - floor_like.mean() < 0.9
