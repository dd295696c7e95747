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


def test_a_fallback_is_visible_in_grounding_json_the_log_and_the_overlays(tmp_path):
    from tests.grounding.test_grounder import _stereo_rig
    from zerodex.grounding.report import method_label

    rig = _stereo_rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam1"}, null_labels={"GRASP"}, decline_views={"cam1"})
    cap = _capture(rig)
    result = Grounder(vlm, GrounderConfig(affordance="off", refine=False)).ground_sync(cap, _known())
    path = write_grounding_run(tmp_path, result, cap, _known())
    doc = json.loads(path.read_text())
    grasp = next(k for k in doc["keypoints"] if k["label"] == "GRASP")
    assert grasp["fallback"] == "stereo_partner_vote" and grasp["confidence"] == 0.3 and grasp["failure_reason"] is None
    assert [b["view"] for b in grasp["fallback_ballots"]] == ["cam1", "cam0b"] and grasp["fallback_ballots"][0]["renumbered"]
    assert grasp["fallback_trail"][-1] == "stereo_partner_vote: point found"
    place = next(k for k in doc["keypoints"] if k["label"] == "WAYPOINT")
    assert place["fallback"] is None and place["confidence"] == 1.0
    log = (tmp_path / "log.txt").read_text()
    assert "(fallback)" in log and "keypoint step0_grasp: ray_voting, fallback stereo_partner_vote, conf 0.3 after:" in log
    label = method_label(result.keypoint("GRASP"))
    assert label == "ray_voting, fallback stereo_partner_vote, conf 0.3"
    assert (tmp_path / "markers" / "step0_grasp" / "cam1.renumbered.png").is_file()
    assert (tmp_path / "markers" / "step0_grasp" / "cam0b.png").is_file()
