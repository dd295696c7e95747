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
