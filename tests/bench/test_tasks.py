"""The task benchmark's bookkeeping: jobs per scenario x arm x seed, rows with the failure
breakdown, the frozen hash, and the command's table and JSON (episodes faked here; the real
episode runs in tests/cli/test_run_cli.py)."""

import json

import pytest
from typer.testing import CliRunner

from zerodex.bench import tasks
from zerodex.cli.app import app


def _fake_episode(settings, run_dir, resume=False, progress=None):
    ok = settings["grounding"] == "ours" and settings["seed"] % 2 == 0
    key = None if ok else ("motion_infeasible:collision" if settings["grounding"] == "ours" else "grounding")
    return {"scenario": settings["scenario"], "seed": settings["seed"], "grounding_method": settings["grounding"],
            "views": settings["views"], "success": ok, "failure_key": key, "wall_s_total": 2.0,
            "wall_s": {"grounding": 1.0, "motion": 0.5}, "build_s": 0.5}


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(tasks, "run_sim_episode", _fake_episode)


def test_rows_count_successes_and_break_failures_down_by_stage(fake, tmp_path):
    settings = tasks.TaskBenchSettings(scenarios=("throw_away_trash",), seeds=(0, 1, 2, 3),
                                       arms=(("ours", 3), ("rgbd_stereo", 5)), workers=1, runs_dir=str(tmp_path))
    report = tasks.run_task_bench(settings)
    ours, stereo = report.results
    assert (ours["method"], ours["views"], ours["successes"], ours["episodes"]) == ("ours", 3, 2, 4)
    assert ours["success_frac"] == 0.5 and ours["failures"] == {"motion_infeasible:collision": 2}
    assert stereo["successes"] == 0 and stereo["failures"] == {"grounding": 4}
    assert report.stage_wall_s == {"grounding": 1.0, "motion": 0.5, "build": 0.5}
    assert len(report.episodes) == 8 and report.episodes[0]["seed"] == 0
    # every episode leaves its document in its run folder, and the JSON lists each one
    doc = json.loads((tmp_path / "throw_away_trash-ours-3v-1" / "episode.json").read_text())
    assert doc["seed"] == 1 and doc["success"] is False and doc["failure_key"] == "motion_infeasible:collision"
    lines = tasks.report_to_json(report, {"cpu": "test"})["episodes"]
    assert [(e["method"], e["seed"], e["success"]) for e in lines[:4]] == [("ours", s, s % 2 == 0) for s in range(4)]
    assert lines[0] == {"scenario": "throw_away_trash", "method": "ours", "views": 3, "seed": 0, "success": True,
                        "failure_key": None, "wall_s": 2.0}


def test_the_frozen_hash_follows_the_scenario_files():
    a = tasks.frozen_hash()
    assert a == tasks.frozen_hash() and len(a) == 16


def test_an_episode_that_crashes_is_counted_with_its_exception(monkeypatch, tmp_path):
    def boom(settings, run_dir, resume=False, progress=None):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(tasks, "run_sim_episode", boom)
    settings = tasks.TaskBenchSettings(scenarios=("throw_away_trash",), seeds=(0,), arms=(("ours", 5),), workers=1,
                                       runs_dir=str(tmp_path))
    row = tasks.run_task_bench(settings).results[0]
    assert row["successes"] == 0 and row["failures"] == {"crash:RuntimeError": 1}


def test_the_command_prints_one_json_object_with_the_rows(fake):
    result = CliRunner().invoke(app, ["bench", "tasks", "--json", "--episodes", "2", "--scenarios", "throw_away_trash",
                                      "--arms", "ours:3", "--workers", "1"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["vlm"].startswith("simulated VLM") and len(doc["frozen_hash"]) == 16
    row = doc["results"][0]
    assert set(row) >= {"scenario", "method", "views", "episodes", "successes", "success_frac", "failures",
                        "wall_s_per_episode"}


@pytest.mark.parametrize("args, message", [
    (["--arms", "lidar:3"], "--arms"),
    (["--executor", "slurm"], "--executor"),
    (["--scenarios", "nope"], "unknown scenario"),
    (["--video"], "--runs-dir"),
])
def test_bad_options_are_one_red_line(args, message):
    result = CliRunner().invoke(app, ["bench", "tasks", *args])
    assert result.exit_code == 2 and message in result.output
