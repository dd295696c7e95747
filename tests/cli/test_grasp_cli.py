"""`zerodex grasp generate`: grasps.json, a contact sheet and a log on a library can; bad input is one red line."""

import json

from PIL import Image
from typer.testing import CliRunner

from zerodex.cli.app import app

runner = CliRunner()


def test_generate_on_a_library_can_writes_grasps_a_sheet_and_a_log(tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    out = tmp_path / "run"
    result = runner.invoke(app, ["grasp", "generate", "--category", "can", "--seed", "0", "--num", "1", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["run_dir"] == str(out) and summary["region"]["source"] == "ground_truth"
    assert summary["counts"]["validated"] == 1 and summary["counts"]["closed"] > 10
    assert summary["best"][0]["passed"], summary["best"]
    doc = json.loads((out / "grasps.json").read_text())
    assert doc["format"] == "zerodex-grasps" and len(doc["grasps"]) == summary["counts"]["closed"]
    best = doc["grasps"][0]
    assert len(best["q_grasp_12"]) == 12 and len(best["q_squeeze_rad"]) == 6
    assert best["validation"]["passed"] and len(best["validation"]["axes"]) == 12
    assert doc["grasps"][1]["validation"] is None  # only --num are validated
    assert "ground-truth" in (out / "grasp.log").read_text()
    w, h = Image.open(out / "contact_sheet.png").size
    assert w > 600 and h > 250


def test_unknown_category_and_method_are_user_errors(tmp_path):
    result = runner.invoke(app, ["grasp", "generate", "--category", "nope", "--out", str(tmp_path / "a")])
    assert result.exit_code == 2 and "unknown category" in result.output
    result = runner.invoke(app, ["grasp", "generate", "--category", "can", "--method", "optimize", "--out", str(tmp_path / "b")])
    assert result.exit_code == 2 and "only 'template'" in result.output


def test_generate_refuses_an_empty_out_before_any_work():
    from typer.testing import CliRunner

    from zerodex.cli.app import app

    result = CliRunner().invoke(app, ["grasp", "generate", "--category", "mug", "--out", "", "--json"])
    assert result.exit_code == 2
    assert "--out" in json.loads(result.stdout)["error"]["message"]
