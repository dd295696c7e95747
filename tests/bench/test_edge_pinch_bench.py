"""`zerodex bench edge-pinch`: the wrapper put over the edge, the pipeline's edge pinch in physics,
a table or one JSON object; bad settings are user errors."""

import json

import pytest
from typer.testing import CliRunner

from zerodex.cli.app import app

runner = CliRunner()


@pytest.mark.slow
def test_one_placement_runs_end_to_end_and_reports_json():
    result = runner.invoke(app, ["bench", "edge-pinch", "--placements", "1", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output)
    assert doc["vlm"].startswith("simulated VLM") and doc["seed"] == 101 and doc["episodes_run"] == 1
    assert doc["settings"]["pitches_deg"] == [25.0, 20.0] and doc["settings"]["squeeze_rad"] == 0.1
    episode = doc["episodes"][0]
    assert episode["past_m"] == pytest.approx(0.027) and episode["success"] is True and episode["failure"] is None
    assert episode["grasp"].startswith("edge_pinch")
    assert doc["machine"] and doc["successes"] == 1


def test_a_pitch_out_of_range_is_a_user_error():
    result = runner.invoke(app, ["bench", "edge-pinch", "--pitches", "25,95"])
    assert result.exit_code != 0 and "pitches_deg" in result.output
    result = runner.invoke(app, ["bench", "edge-pinch", "--pitches", "x"])
    assert result.exit_code != 0 and "--pitches" in result.output
