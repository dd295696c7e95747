"""`zerodex capture`: a rig file and a sources TOML of video files into a capture directory."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from zerodex.capture import load_capture
from zerodex.cli.app import app
from zerodex.geometry.rig_io import rig_to_dict, save_rig

from tests.rig.camera_doubles import make_rig, write_video

runner = CliRunner()


def test_capture_from_video_sources_writes_the_pipeline_format(tmp_path):
    rig = make_rig(("left", "right"))
    save_rig(rig, tmp_path / "rig.json")
    toml = tmp_path / "sources.toml"
    toml.write_text("".join(f'[cameras.{n}]\nkind = "opencv"\ndevice = "{write_video(tmp_path / f"{n}.avi", (9, 99, 199))}"\n'
                            for n in rig.names))
    out = tmp_path / "cap"
    res = runner.invoke(app, ["capture", "--rig", str(tmp_path / "rig.json"), "--sources", str(toml), "--out", str(out),
                              "--instruction", "wipe the table", "--max-spread-ms", "5000", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["cameras"] == ["left", "right"] and summary["depth"] == [] and summary["warnings"] == []
    cap = load_capture(out)
    assert cap.instruction == "wipe the table" and cap.images["left"].shape == (48, 64, 3)


def test_capture_reads_sources_from_rig_json_and_names_a_missing_one(tmp_path):
    rig = make_rig(("left", "right"))
    doc = rig_to_dict(rig)
    doc["cameras"][0]["source"] = {"kind": "opencv", "device": str(write_video(tmp_path / "l.avi", (1, 2, 3)))}
    (tmp_path / "rig.json").write_text(json.dumps(doc))
    res = runner.invoke(app, ["capture", "--rig", str(tmp_path / "rig.json"), "--out", str(tmp_path / "c")])
    assert res.exit_code == 2 and "no source for camera(s) right" in res.stderr
    doc["cameras"][1]["source"] = {"kind": "opencv", "device": str(write_video(tmp_path / "r.avi", (1, 2, 3)))}
    (tmp_path / "rig.json").write_text(json.dumps(doc))
    res = runner.invoke(app, ["capture", "--rig", str(tmp_path / "rig.json"), "--out", str(tmp_path / "c"), "--max-spread-ms", "5000"])
    assert res.exit_code == 0, res.output
    assert "captured 2 camera(s) (0 with depth)" in res.stdout and str(tmp_path / "c") in res.stdout


def test_capture_with_objects_estimates_the_marked_objects_poses(tmp_path):
    import numpy as np

    from zerodex.known_objects import load_known_objects
    from tests.rig import guide_scene as scene

    rig = scene.true_rig()
    save_rig(rig, tmp_path / "rig.json")
    (tmp_path / "sources.toml").write_text(scene.sources_toml(scene.write_videos(tmp_path / "videos", rig, frames=1)))
    scene.write_objects(tmp_path / "scene")
    out = tmp_path / "cap"
    res = runner.invoke(app, ["capture", "--rig", str(tmp_path / "rig.json"), "--sources", str(tmp_path / "sources.toml"),
                              "--objects", str(tmp_path / "scene"), "--out", str(out), "--max-spread-ms", "5000", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["objects"]["found"] == ["box_0", "table"] and summary["objects"]["missing"] == []
    box = next(o for o in load_known_objects(out) if o.name == "box_0")
    assert np.linalg.norm(box.T_world_obj[:3, 3] - scene.BOX_CENTRE_WORLD) < 0.005
    # an objects folder without objects.json is one line
    res = runner.invoke(app, ["capture", "--rig", str(tmp_path / "rig.json"), "--sources", str(tmp_path / "sources.toml"),
                              "--objects", str(tmp_path / "videos"), "--out", str(tmp_path / "c2")])
    assert res.exit_code == 2 and "no objects/objects.json" in res.stderr
