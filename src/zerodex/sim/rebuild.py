"""Rebuild the simulated scene behind a saved simulated capture, from its scene.json.

A saved capture holds no segmentation, so the simulated VLM cannot answer from it alone; the
scene is deterministic in (scenario, seed, cameras, image size), so it is rebuilt, rendered as
the capture was (shadows, reflections) and checked against the saved images.
"""

from __future__ import annotations

import numpy as np

from zerodex.capture import Capture
from zerodex.sim.errors import SimError

#: Mean absolute difference (0..255) above which a rebuilt view is reported as not matching.
IMAGE_MATCH_TOLERANCE = 2.0


def rebuild_scene(capture: Capture):
    """The `SimScene` that produced `capture`; SimError if the capture is not a simulated one.

    The rebuilt scene uses the capture's own rig (so a subset of views or a changed image size
    is honoured). A mismatch between the rebuilt and the saved images raises SimError.
    """
    from zerodex.sim.scene import make_scene

    doc = capture.scene
    if not doc or doc.get("format") != "zerodex-sim-scene":
        raise SimError(
            f"{capture.source}: not a simulated capture (no scene.json from `zerodex sim render`); the simulated VLM "
            "answers only for simulated scenes: use --vlm gemini or --vlm openai for real captures"
        )
    from zerodex.sim.scenarios import get_scenario, list_scenarios

    where = f"{capture.source}/scene.json"
    for key in ("scenario", "seed"):
        if key not in doc:
            raise SimError(f"{where}: missing field '{key}'")
    scenario, seed = doc["scenario"], doc["seed"]
    if not isinstance(scenario, str) or not scenario:
        raise SimError(f"{where}: field 'scenario' must be a scenario name, got {scenario!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SimError(f"{where}: field 'seed' must be a non-negative integer, got {seed!r}")
    try:
        get_scenario(scenario)
    except SimError:
        raise SimError(f"{where}: field 'scenario' names an unknown scenario '{scenario}' (known: {', '.join(list_scenarios())})") from None
    scene = make_scene(scenario, seed, rig=capture.rig)
    views = scene.render(  # as the capture was rendered: shadows change the images
        depth=False, segmentation=False, shadows=bool(doc.get("shadows")), reflections=bool(doc.get("reflections"))
    )
    for name, view in views.items():
        diff = float(np.mean(np.abs(view.rgb.astype(np.int16) - capture.images[name].astype(np.int16))))
        if diff > IMAGE_MATCH_TOLERANCE:
            scene.close()
            raise SimError(
                f"{capture.source}: camera '{name}': the rebuilt scene '{scenario}' seed {seed} does not match the saved "
                f"image (mean difference {diff:.1f} of 255); was the capture edited or made by another version?"
            )
    return scene
