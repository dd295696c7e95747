"""`zerodex bench render`: the JSON document and the timing of both modes."""

import json

from typer.testing import CliRunner

from zerodex.bench.machine import machine_info
from zerodex.bench.render import report_to_json, run_render_bench, summary_line
from zerodex.cli.app import app


def test_report_has_both_modes_with_positive_rates():
    report = run_render_bench(width=64, height=48, n_cameras=2, rounds=2)
    doc = json.loads(json.dumps(report_to_json(report, machine_info())))
    assert [r["mode"] for r in doc["results"]] == ["rgb", "rgbd"]
    for r in doc["results"]:
        assert (r["width"], r["height"], r["cameras"]) == (64, 48, 2)
        assert r["camera_frames_per_s"] > 0 and r["seconds"] > 0
    assert doc["machine"]["cores"] and doc["shadows"] is False
    assert "camera-frames/s" in summary_line(report)


def test_cli_prints_one_json_object():
    result = CliRunner().invoke(app, ["bench", "render", "--json", "--rounds", "1", "--cameras", "1"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert {r["mode"] for r in doc["results"]} == {"rgb", "rgbd"}
    assert all(r["width"] == 640 and r["height"] == 480 and r["cameras"] == 1 for r in doc["results"])
