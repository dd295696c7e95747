"""`zerodex sim list` and `zerodex sim render`: tables, one JSON object, captures and contact sheets."""

import json

import numpy as np
from PIL import Image
from typer.testing import CliRunner

import pytest

from zerodex.capture import CaptureError, load_capture
from zerodex.cli.app import app
from zerodex.sim.scenarios import SUITE_ORDER, list_scenarios

runner = CliRunner()


def test_list_prints_a_table_and_json_with_every_scenario():
    result = runner.invoke(app, ["sim", "list"])
    assert result.exit_code == 0, result.output
    for name in SUITE_ORDER:
        assert name in result.output
    assert f"{len(list_scenarios())} scenarios" in result.output
    result = runner.invoke(app, ["sim", "list", "--json"])
    doc = json.loads(result.stdout)
    assert [s["name"] for s in doc["scenarios"]] == list_scenarios()  # the suite first, in its order
    assert all(s["success"] and s["instructions"] for s in doc["scenarios"])


def test_list_shows_the_success_conditions_that_evaluate_success_judges():
    from zerodex.sim.ground_truth import condition_summary, evaluate_success
    from zerodex.sim.scenarios import get_scenario
    from zerodex.sim.scene import make_scene

    doc = json.loads(runner.invoke(app, ["sim", "list", "--json"]).stdout)
    for entry in doc["scenarios"]:
        spec = get_scenario(entry["name"]).spec
        assert [c["summary"] for c in entry["success"]] == [condition_summary(c) for c in spec.success]
        assert [c["condition"]["kind"] for c in entry["success"]] == [c.kind for c in spec.success]
    by_name = {e["name"]: e for e in doc["scenarios"]}
    assert by_name["wok_toss"]["success"][0]["needs_history"] is True and by_name["hammer"]["skill"] == "hammer"
    scene = make_scene("hammer", 0, n_cameras=1, width=32, height=24, include_robot=False)
    result = evaluate_success(scene.scenario.spec, scene.world, None)
    scene.close()
    assert [c["summary"] for c in result["conditions"]] == [c["summary"] for c in by_name["hammer"]["success"]]
    table = runner.invoke(app, ["sim", "list"]).output
    assert "moved_down" in table and "left_and_returned" in table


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
    assert result.exit_code == 2 and "unknown scenario 'nope'" in result.stderr


def test_render_into_an_unwritable_folder_is_one_line_naming_it(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    args = ["sim", "render", "--scenario", "throw_away_trash", "--out", str(blocker / "cap")]
    result = runner.invoke(app, [*args, "--cameras", "1", "--width", "64", "--height", "48", "--no-depth"])
    assert result.exit_code == 2, result.output
    assert str(blocker / "cap") in result.stderr and "cannot create" in result.stderr and "Traceback" not in result.stderr


SMALL = ["--cameras", "1", "--width", "64", "--height", "48", "--no-depth"]


def test_render_refuses_a_non_empty_folder_it_did_not_write_and_leaves_it_untouched(tmp_path):
    out = tmp_path / "mine"
    (out / "images").mkdir(parents=True)
    (out / "depth").mkdir()
    files = {"images/photo.png": b"png", "depth/photo.npy": b"npy", "instruction.txt": b"mine", "scene.json": b"{}"}
    for rel, data in files.items():
        (out / rel).write_bytes(data)
    result = runner.invoke(app, ["sim", "render", "--scenario", "throw_away_trash", "--out", str(out), *SMALL])
    assert result.exit_code == 2, result.output
    assert "zerodex did not write" in result.stderr and "--force" in result.stderr
    assert {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()} == files


def test_render_refuses_an_empty_out_instead_of_writing_into_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "instruction.txt").write_text("mine")
    result = runner.invoke(app, ["sim", "render", "--scenario", "throw_away_trash", "--out", "", *SMALL])
    assert result.exit_code == 2 and "--out: an empty path" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["instruction.txt"]


@pytest.mark.parametrize("args, words", [(["--seed", "-1"], "--seed"), (["--width", "100000"], "--width"),
                                         (["--height", "5000"], "--height"), (["--seeds", "3"], "--seeds")])
def test_render_bounds_its_options_with_one_line_before_any_work(tmp_path, args, words):
    result = runner.invoke(app, ["sim", "render", "--scenario", "throw_away_trash", "--out", str(tmp_path / "r"), *args])
    assert result.exit_code == 2 and words in result.stderr and "Traceback" not in result.stderr, result.output
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_an_interrupted_render_leaves_no_loadable_capture_and_a_rerun_cleans_only_its_own_files(tmp_path, monkeypatch):
    import zerodex.capture

    out = tmp_path / "cap"
    base = ["sim", "render", "--scenario", "throw_away_trash", "--out", str(out), "--width", "64", "--height", "48", "--no-depth"]
    assert runner.invoke(app, [*base, "--cameras", "2"]).exit_code == 0
    (out / "notes.txt").write_text("the user's")
    real_save_png = zerodex.capture.save_png

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(zerodex.capture, "save_png", interrupted)  # Ctrl-C while the contact sheet is written
    result = runner.invoke(app, [*base, "--cameras", "1"])
    assert result.exit_code == 130 and "interrupted" in result.stderr
    with pytest.raises(CaptureError, match=r"incomplete capture"):
        load_capture(out)
    monkeypatch.setattr(zerodex.capture, "save_png", real_save_png)
    result = runner.invoke(app, [*base, "--cameras", "1"])
    assert result.exit_code == 0, result.output
    assert load_capture(out).rig.names == ("front_left",)
    assert not (out / "images" / "front_right.png").exists()  # the first render's, removed as its own
    assert (out / "notes.txt").read_text() == "the user's"
