"""`zerodex sim list` and `zerodex sim render`: tables, one JSON object, captures and contact sheets."""

import json

import numpy as np
from PIL import Image
from typer.testing import CliRunner

from zerodex.capture import load_capture
from zerodex.cli.app import app
from zerodex.sim.errors import SimError
from zerodex.sim.scenarios import SUITE_ORDER

runner = CliRunner()


def test_list_prints_a_table_and_json_with_every_scenario():
    result = runner.invoke(app, ["sim", "list"])
    assert result.exit_code == 0, result.output
    for name in SUITE_ORDER:
        assert name in result.output
    assert "7 scenarios" in result.output
    result = runner.invoke(app, ["sim", "list", "--json"])
    doc = json.loads(result.stdout)
    assert [s["name"] for s in doc["scenarios"]] == list(SUITE_ORDER)
    assert all(s["success"] and s["instructions"] for s in doc["scenarios"])


def test_render_writes_a_capture_and_a_contact_sheet(tmp_path):
    out = tmp_path / "cap"
    args = ["sim", "render", "--scenario", "place_pot_on_stove", "--seed", "2", "--out", str(out)]
    result = runner.invoke(app, [*args, "--cameras", "2", "--width", "160", "--height", "120", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    (entry,) = doc["captures"]
    assert entry["scenario"] == "place_pot_on_stove" and entry["seed"] == 2 and entry["success"] is False
    capture = load_capture(out)
    assert capture.rig.names == ("front_left", "front_right")
    assert capture.instruction == "place the pot on the stove"
    assert set(capture.depth) == {"front_left", "front_right"}
    assert capture.scene["scenario"] == "place_pot_on_stove" and capture.scene["seed"] == 2
    assert "pot" in capture.scene["objects"] and "visible_fraction" in capture.scene
    from zerodex.known_objects import load_known_objects

    known = {o.name: o for o in load_known_objects(out)}
    assert "pot" in known and known["table"].fixed and not known["pot"].fixed
    sheet = np.asarray(Image.open(out / "contact_sheet.png"))
    assert sheet.shape == (120, 320, 3)
    # the sheet holds the images (the caption covers a corner of each)
    assert np.array_equal(sheet[60:, 160:], capture.images["front_right"][60:])


def test_render_all_renders_the_suite_with_the_path_printed_last(tmp_path):
    result = runner.invoke(
        app, ["sim", "render", "--all", "--out", str(tmp_path), "--cameras", "1", "--width", "64", "--height", "48", "--no-depth"]
    )
    assert result.exit_code == 0, result.output
    assert result.stdout.strip().splitlines()[-1] == str(tmp_path)
    for name in SUITE_ORDER:
        folder = tmp_path / name / "seed0"
        assert (folder / "contact_sheet.png").is_file() and (folder / "images" / "front_left.png").is_file()
        assert not (folder / "depth").exists()


def test_render_needs_exactly_one_of_scenario_and_all():
    result = runner.invoke(app, ["sim", "render"])
    assert result.exit_code == 2 and "--scenario NAME or --all" in result.output
    result = runner.invoke(app, ["sim", "render", "--scenario", "nope"])
    assert isinstance(result.exception, SimError) and "unknown scenario 'nope'" in str(result.exception)


def test_render_into_an_unwritable_folder_is_a_sim_error_naming_it(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    args = ["sim", "render", "--scenario", "throw_away_trash", "--out", str(blocker / "cap")]
    result = runner.invoke(app, [*args, "--cameras", "1", "--width", "64", "--height", "48", "--no-depth"])
    assert isinstance(result.exception, SimError), result.exception
    assert str(blocker / "cap") in str(result.exception) and "cannot write" in str(result.exception)
