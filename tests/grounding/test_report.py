"""The run directory of a grounding: grounding.json and pictures, with nothing left from an earlier run."""

import json

from tests.grounding.test_grounder import POINTS, OracleVLM, _capture, _known, _rig
from zerodex.capture import Capture
from zerodex.grounding.grounder import Grounder, GrounderConfig
from zerodex.grounding.report import write_grounding_run


def _run(rig, null_views=()):
    cap = _capture(rig)
    result = Grounder(OracleVLM(rig, POINTS, null_views=null_views), GrounderConfig(affordance="off", refine=False)).ground_sync(cap, _known())
    return result, cap


def test_grounding_json_names_every_view_and_keypoint(tmp_path):
    rig = _rig(3)
    result, cap = _run(rig)
    path = write_grounding_run(tmp_path, result, cap, _known())
    doc = json.loads(path.read_text())
    assert doc["format"] == "zerodex-grounding" and doc["views"] == ["cam0", "cam1", "cam2"]
    assert {k["label"] for k in doc["keypoints"]} == {"GRASP", "WAYPOINT"}
    assert sorted(p.name for p in (tmp_path / "overlays").iterdir()) == ["cam0.png", "cam1.png", "cam2.png"]


def test_rewriting_a_run_directory_removes_pictures_of_an_earlier_run(tmp_path):
    rig = _rig(5)
    result, cap = _run(rig, null_views={"cam2", "cam3", "cam4"})  # ray voting: marker images
    write_grounding_run(tmp_path, result, cap, _known())
    assert list((tmp_path / "markers").rglob("*.png"))
    small = rig.subset(["cam0", "cam1"])
    cap2 = Capture(rig=small, images={n: cap.images[n] for n in small.names}, instruction=cap.instruction)
    result2 = Grounder(OracleVLM(small, POINTS), GrounderConfig(affordance="off", refine=False)).ground_sync(cap2, _known())
    assert not result2.marked_views or not any(result2.marked_views.values())
    write_grounding_run(tmp_path, result2, cap2, ())
    assert sorted(p.name for p in (tmp_path / "overlays").iterdir()) == ["cam0.png", "cam1.png"]
    assert not list((tmp_path / "markers").rglob("*.png"))
    assert not (tmp_path / "scene_3d.png").exists()
