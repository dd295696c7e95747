"""`zerodex grasp generate` (library ground truth, and a capture with its grounding) and `zerodex grasp
export`: grasps.json, a contact sheet, a log, the DexGraspBench layout; bad input is one red line."""

import json

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from zerodex.cli.app import app

runner = CliRunner()


def test_generate_on_a_library_can_writes_grasps_a_sheet_and_a_log(tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    out = tmp_path / "run"
    result = runner.invoke(app, ["grasp", "generate", "--category", "can", "--seed", "0", "--num", "1", "--method", "template",
                                 "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["run_dir"] == str(out) and summary["region"]["source"] == "ground_truth"
    assert summary["counts"]["validated"] == 1 and summary["counts"]["candidates"] > 10
    assert summary["best"][0]["passed"], summary["best"]
    doc = json.loads((out / "grasps.json").read_text())
    assert doc["format"] == "zerodex-grasps" and len(doc["grasps"]) == summary["counts"]["candidates"]
    assert len(doc["region"]["points_obj"]) == summary["region"]["points"] == len(doc["region"]["normals_obj"])
    assert all((out / "object" / f).is_file() for f in doc["object_pieces"]["files"])
    best = doc["grasps"][0]
    assert len(best["q_grasp_12"]) == 12 and len(best["q_squeeze_rad"]) == 6
    assert best["validation"]["passed"] and len(best["validation"]["axes"]) == 12
    assert doc["grasps"][1]["validation"] is None  # only --num are validated
    assert "ground-truth" in (out / "grasp.log").read_text()
    w, h = Image.open(out / "contact_sheet.png").size
    assert w > 600 and h > 250
    # export, defaulting to the newest runs/*/grasps.json
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "r").symlink_to(out)
    result = runner.invoke(app, ["grasp", "export", "--format", "dexgraspbench", str(tmp_path / "dgb"), "--json"])
    assert result.exit_code == 0, result.output
    exp = json.loads(result.stdout)
    assert exp["grasps"] == 1 and exp["object_code"] == "can"
    rec = np.load(tmp_path / "dgb/graspdata/can/scale100_pose000/0.npy", allow_pickle=True).item()
    assert np.allclose(rec["grasp_qpos"][7:], best["q_grasp_12"])


def test_unknown_category_method_and_mixed_modes_are_user_errors(tmp_path):
    result = runner.invoke(app, ["grasp", "generate", "--category", "nope", "--out", str(tmp_path / "a")])
    assert result.exit_code == 2 and "unknown category" in result.output
    result = runner.invoke(app, ["grasp", "generate", "--category", "can", "--method", "best", "--out", str(tmp_path / "b")])
    assert result.exit_code == 2 and "expected one of" in result.output
    result = runner.invoke(app, ["grasp", "generate", "--category", "can", "--capture", str(tmp_path), "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "either" in result.output
    result = runner.invoke(app, ["grasp", "generate", "--capture", str(tmp_path), "--out", str(tmp_path / "d")])
    assert result.exit_code == 2 and "together" in result.output
    result = runner.invoke(app, ["grasp", "export", str(tmp_path / "e"), "--grasps", str(tmp_path / "none.json")])
    assert result.exit_code == 2 and "no such file" in result.output


def test_generate_refuses_an_empty_out_before_any_work():
    result = CliRunner().invoke(app, ["grasp", "generate", "--category", "mug", "--out", "", "--json"])
    assert result.exit_code == 2
    assert "--out" in json.loads(result.stdout)["error"]["message"]


@pytest.fixture(scope="module")
def grounded(tmp_path_factory):
    """A small simulated capture (3 cameras, 320x240) and its grounding by the simulated VLM."""
    root = tmp_path_factory.mktemp("grounded")
    cap, g = root / "cap", root / "g"
    result = runner.invoke(app, ["sim", "render", "--scenario", "throw_away_trash", "--seed", "0", "--cameras", "3",
                                 "--width", "320", "--height", "240", "--out", str(cap)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["ground", "--capture", str(cap), "--vlm", "sim", "--out", str(g), "--json"])
    assert result.exit_code == 0, result.output
    return cap, g / "grounding.json"


@pytest.mark.slow
def test_generate_on_a_grounded_capture_then_export(grounded, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    cap, grounding = grounded
    gdoc = json.loads(grounding.read_text())
    region = gdoc["affordance"]["region"]
    assert region["sampling"] == "dense" and len(region["points_obj"]) == region["sample_count"] > 100
    out = tmp_path / "run"
    result = runner.invoke(app, ["grasp", "generate", "--capture", str(cap), "--grounding", str(grounding), "--num", "1",
                                 "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["region"]["source"] == "grounded" and "simulated VLM" in summary["region"]["label"]
    assert summary["known_object"] == gdoc["affordance"]["object"] and summary["counts"]["validated"] == 1
    assert "table" in summary["obstacles"] and "table" in summary["best"][0]["obstacle_clearance_m"]
    doc = json.loads((out / "grasps.json").read_text())
    # the region read back is the grounding's, in the object frame
    assert np.allclose(doc["region"]["points_obj"], region["points_obj"], atol=1e-6)
    assert (out / "contact_sheet.png").is_file() and "not in the grasp scene" in (out / "grasp.log").read_text()
    result = runner.invoke(app, ["grasp", "export", "--grasps", str(out / "grasps.json"), str(tmp_path / "dgb")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "dgb/graspdata/trash/scale100_pose000/0.npy").is_file()
