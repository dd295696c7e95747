"""Rebuilding the simulated scene behind a saved simulated capture."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from zerodex.capture import load_capture
from zerodex.cli.sim import render_scene_to
from zerodex.sim.errors import SimError
from zerodex.sim.rebuild import rebuild_scene


@pytest.mark.slow
def test_a_capture_rendered_with_shadows_rebuilds_and_matches(tmp_path):
    render_scene_to("throw_away_trash", 0, tmp_path / "cap", n_cameras=2, width=160, height=120, depth=False, shadows=True)
    capture = load_capture(tmp_path / "cap")
    assert capture.scene["shadows"] is True
    scene = rebuild_scene(capture)
    try:
        assert scene.seed == 0 and list(scene.rig.names) == ["front_left", "front_right"]
    finally:
        scene.close()


def test_an_edited_capture_is_refused(tmp_path):
    render_scene_to("throw_away_trash", 0, tmp_path / "cap", n_cameras=1, width=160, height=120, depth=False)
    capture = load_capture(tmp_path / "cap")
    assert capture.scene["shadows"] is False
    edited = capture.images["front_left"].copy()
    edited[:] = 255 - edited
    capture = type(capture)(rig=capture.rig, images={"front_left": edited}, depth={}, instruction=capture.instruction,
                            scene=capture.scene, source=capture.source)
    with pytest.raises(SimError, match="does not match"):
        rebuild_scene(capture)


def _capture_with_scene(scene_doc):
    import numpy as np

    from tests.geometry.helpers import make_camera
    from zerodex.capture import Capture
    from zerodex.geometry.rig import Rig

    rig = Rig((make_camera("front_left", width=32, height=24),))
    return Capture(rig=rig, images={"front_left": np.zeros((24, 32, 3), np.uint8)}, scene=scene_doc, source="caps/x")


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"scenario": "no_such_scenario", "seed": 0}, r"caps/x/scene.json: field 'scenario' names an unknown scenario 'no_such_scenario' \(known: .*throw_away_trash"),
        ({"scenario": "throw_away_trash", "seed": -1}, r"caps/x/scene.json: field 'seed' must be a non-negative integer, got -1"),
        ({"scenario": "throw_away_trash", "seed": 1.5}, r"caps/x/scene.json: field 'seed' must be a non-negative integer, got 1.5"),
        ({"scenario": "throw_away_trash"}, r"caps/x/scene.json: missing field 'seed'"),
        ({"scenario": 7, "seed": 0}, r"caps/x/scene.json: field 'scenario' must be a scenario name, got 7"),
    ],
)
def test_a_scene_json_with_a_bad_scenario_or_seed_names_the_file_and_field(fields, message):
    capture = _capture_with_scene({"format": "zerodex-sim-scene", "version": 1, **fields})
    with pytest.raises(SimError, match=message):
        rebuild_scene(capture)
