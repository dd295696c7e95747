"""`zerodex motion plan`: one JSON object, plan.json and a contact sheet; unknown scenarios are one red line."""

import json

import pytest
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


def _write_grasps_json(path, object_name="pot"):
    from zerodex.bench.motion_problems import scenario_problem
    from zerodex.robot import driver_ranges_rad

    problem = scenario_problem("place_pot_on_stove", 100)
    open_hand = driver_ranges_rad()[:, 0]
    grasps = [{"object": object_name, "label": g.label, "method": "test", "score": g.score,
               "T_obj_palm": g.T_obj_palm.tolist(), "q_pregrasp_rad": open_hand.tolist(),
               "q_squeeze_rad": g.hand_closed_rad.tolist(), "validation": {"passed": i % 2 == 0}}
              for i, g in enumerate(problem.candidates)]
    path.write_text(json.dumps({"object": object_name, "grasps": grasps}))



@pytest.mark.slow
def test_plan_takes_the_grasps_of_a_grasps_json_and_writes_a_gif(tmp_path):
    grasps = tmp_path / "grasps.json"
    _write_grasps_json(grasps)
    out = tmp_path / "run"
    result = runner.invoke(app, ["motion", "plan", "--scenario", "place_pot_on_stove", "--seed", "100", "--out", str(out),
                                 "--grasp", str(grasps), "--gif", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["feasible"] and summary["grasps_from"] == str(grasps) and summary["candidates"] == 16
    gif = Image.open(out / "replay.gif")
    assert gif.n_frames > 10


def test_grasps_json_for_another_object_is_a_user_error(tmp_path):
    grasps = tmp_path / "grasps.json"
    grasps.write_text(json.dumps({"object": "mug", "grasps": [{"T_obj_palm": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}]}))
    result = runner.invoke(app, ["motion", "plan", "--scenario", "place_pot_on_stove", "--seed", "100", "--out",
                                 str(tmp_path / "run"), "--grasp", str(grasps)])
    assert result.exit_code == 2 and "mug" in result.output


def test_a_grasps_json_carries_each_grasps_approach_direction_and_a_bad_one_names_its_entry(tmp_path, capsys):
    import numpy as np

    from zerodex.cli.motion import candidates_from_grasps_json

    eye = np.eye(4).tolist()
    entry = {"T_obj_palm": eye, "score": 1.0, "q_squeeze_rad": [0.5] * 6, "q_pregrasp_rad": [0.0] * 6}
    path = tmp_path / "grasps.json"
    path.write_text(json.dumps({"object": "pot", "grasps": [dict(entry, approach_palm=[0.5, 0.0, 0.866]), entry]}))
    tilted, straight = candidates_from_grasps_json(path, "pot")
    assert np.allclose(tilted.approach_palm, (0.5, 0.0, 0.866), atol=1e-3) and straight.approach_palm is None
    path.write_text(json.dumps({"object": "pot", "grasps": [entry, dict(entry, approach_palm=[0.0, 0.0, -1.0])]}))
    with pytest.raises(SystemExit) as exc:
        candidates_from_grasps_json(path, "pot")
    assert exc.value.code == 2 and "grasps[1]" in capsys.readouterr().err


def test_slide_drags_the_wrapper_along_the_table_in_physics(tmp_path):
    out = tmp_path / "slide"
    result = runner.invoke(app, ["motion", "slide", "--seed", "1", "--distance", "0.08", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["object"] == "trash" and summary["done"] and summary["drags_executed"] == 1
    assert summary["attempts"][0]["execution"]["completed"], summary["attempts"]
    assert summary["sim_only"]["along_m"] > 0.06 and summary["sim_only"]["across_m"] < 0.02  # it came along
    assert json.loads((out / "slide.json").read_text())["sim_only"] == summary["sim_only"]


def test_slide_to_the_edge_leaves_the_wrapper_over_it(tmp_path):
    result = runner.invoke(app, ["motion", "slide", "--seed", "1", "--to-edge", "--out", str(tmp_path / "edge")])
    assert result.exit_code == 0, result.output
    assert "trash: at the edge" in result.output and "in the simulator" in result.output
    summary = json.loads((tmp_path / "edge" / "slide.json").read_text())
    assert summary["done"] and 0.02 < summary["sim_only"]["past_edge_m"] < 0.04 and summary["sim_only"]["on_table"]


def test_slide_names_a_bad_direction():
    result = runner.invoke(app, ["motion", "slide", "--direction", "0,0", "--json"])
    assert result.exit_code == 2 and "--direction" in json.loads(result.stdout)["error"]["message"]
