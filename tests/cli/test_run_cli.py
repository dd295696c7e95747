"""`zerodex run` end to end on the default scenario: every stage it reaches is recorded, the episode is
judged by the simulator and labelled as the simulated VLM's, and --resume takes the recorded stages."""

import json

import pytest
from typer.testing import CliRunner

from zerodex.cli.app import app
from zerodex.cli.run import HOLD_SCALE_DEFAULT
from zerodex.execution.pipeline import POWER_HOLD_SCALE
from zerodex.execution.stages import STAGES

runner = CliRunner()
FAILURE_PREFIXES = ("grounding", "no_trajectory", "no_grasp", "motion_infeasible:", "execution:", "condition_not_met")


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "trash"
    result = runner.invoke(app, ["run", "--scenario", "throw_away_trash", "--seed", "0", "--no-video", "--json", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out, json.loads(result.stdout)


def test_the_hold_scale_option_defaults_to_the_pipelines():
    assert HOLD_SCALE_DEFAULT == POWER_HOLD_SCALE


@pytest.mark.slow
def test_run_records_every_stage_it_reaches_and_the_simulators_verdict(episode):
    out, doc = episode
    assert doc["run_dir"] == str(out) and doc["vlm"].startswith("simulated VLM")
    assert json.loads((out / "episode.json").read_text())["success"] == doc["success"]
    done = doc["stages_done"]
    assert done == list(STAGES[: len(done)]) and "capture" in done and "grounding" in done
    for i, stage in enumerate(done):
        assert (out / "stages" / f"{i:02d}_{stage}.json").is_file()
    assert (out / "capture" / "rig.json").is_file() and (out / "grounding" / "grounding.json").is_file()
    settings = json.loads((out / "run_settings.json").read_text())
    assert settings["recover"] is True  # --recover by default
    assert settings["hold_scale"] == pytest.approx(POWER_HOLD_SCALE)  # --hold-scale's default is the pipeline's
    assert isinstance(doc["success"], bool) and doc["evaluation"]["conditions"]
    if doc["success"]:
        assert doc["failure_key"] is None and done == list(STAGES)
    else:
        assert doc["failure_key"].startswith(FAILURE_PREFIXES)
        if doc["failure"] is not None:
            assert (out / "stages" / f"{STAGES.index(doc['failure']['stage']):02d}_{doc['failure']['stage']}.failed.json").is_file()


@pytest.mark.slow
def test_resume_takes_the_recorded_stages(episode, tmp_path):
    import shutil

    out, first = episode
    run = tmp_path / "resumed"
    shutil.copytree(out, run)
    recorded = first["stages_done"]
    if first["success"]:  # a finished episode: drop what follows the trajectory, so that there is something to resume
        recorded = list(STAGES[:STAGES.index("trajectory") + 1])
        for later in STAGES[len(recorded):]:
            for f in (run / "stages").glob(f"{STAGES.index(later):02d}_{later}.*"):
                f.unlink()
    result = runner.invoke(app, ["run", "--resume", str(run), "--json", "--no-video"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["resumed"] == recorded
    assert doc["wall_s"]["capture"] == 0.0 and doc["wall_s"]["grounding"] == 0.0
    assert doc["stages_done"][:len(recorded)] == recorded


@pytest.mark.slow
def test_resuming_a_finished_run_keeps_the_simulators_recorded_verdict(episode, tmp_path):
    import shutil

    out, first = episode
    if first["stages_done"] != list(STAGES):
        pytest.skip("the default episode did not run to the end on this machine")
    run = tmp_path / "again"
    shutil.copytree(out, run)
    result = runner.invoke(app, ["run", "--resume", str(run), "--json", "--no-video"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    # nothing was executed now, so the fresh scene is not judged: the verdict recorded when it ran is kept
    assert doc["resumed"] == list(STAGES) and doc["evaluation_recorded"] is True
    assert doc["success"] == first["success"] and doc["evaluation"] == first["evaluation"]


@pytest.mark.parametrize("args, message", [
    (["--scenario", "nope"], "unknown scenario"),
    (["--grounding", "lidar"], "--grounding"),
    (["--grasp-method", "magic"], "--grasp-method"),
    (["--instruction", "  "], "--instruction"),
])
def test_bad_options_are_one_red_line_before_anything_runs(args, message, tmp_path):
    result = runner.invoke(app, ["run", *args, "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and message in result.output
    assert not (tmp_path / "r").exists()


def test_resume_of_a_folder_run_did_not_write_is_refused(tmp_path):
    (tmp_path / "x").mkdir()
    result = runner.invoke(app, ["run", "--resume", str(tmp_path / "x")])
    assert result.exit_code == 2 and "run_settings.json" in result.output


def test_the_stage_table_shows_the_first_attempt_and_the_slide_of_a_flat_object():
    from rich.console import Console

    from zerodex.cli.run import stage_table

    doc = {"stages_done": list(STAGES), "resumed": [], "failure": None, "wall_s": {s: 1.0 for s in STAGES},
           "preparation": {"first_failure": {"stage": "motion", "code": "no_grasp", "detail": "x"},
                           "first_wall_s": {"capture": 0.5, "grasps": 2.0}, "slide_wall_s": 16.5,
                           "slide": {"done": True, "past_edge_m": 0.027}}}
    console = Console(width=120, record=True)
    console.print(stage_table(doc, "run"))
    text = console.export_text()
    assert "first attempt" in text and "failed: no_grasp" in text and "2.5" in text
    assert "slide to the edge" in text and "done, 2.7 cm past it" in text and "16.5" in text
