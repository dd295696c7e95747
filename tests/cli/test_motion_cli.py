"""`zerodex motion plan`: one JSON object, plan.json and a contact sheet; unknown scenarios are one red line."""

import json

from PIL import Image
from typer.testing import CliRunner

from zerodex.cli.app import app

runner = CliRunner()


def test_plan_writes_plan_json_and_a_contact_sheet(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(app, ["motion", "plan", "--scenario", "place_pot_on_stove", "--seed", "100", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["feasible"] and summary["object"] == "pot" and summary["run_dir"] == str(out)
    doc = json.loads((out / "plan.json").read_text())
    kinds = [s["kind"] for s in doc["plan"]["segments"]]
    assert kinds == ["transit", "approach", "close", "carry", "release", "retreat", "return"]
    assert Image.open(out / "contact_sheet.png").size[0] > 0


def test_unknown_scenario_is_a_user_error():
    result = runner.invoke(app, ["motion", "plan", "--scenario", "nope"])
    assert result.exit_code == 2 and "unknown scenario" in result.output


def test_plan_refuses_an_empty_out_before_any_work():
    from typer.testing import CliRunner

    from zerodex.cli.app import app

    result = CliRunner().invoke(app, ["motion", "plan", "--scenario", "throw_away_trash", "--out", " ", "--json"])
    assert result.exit_code == 2
    assert "--out" in json.loads(result.stdout)["error"]["message"]
