"""The single-step pipeline's flow: stages in order, each recorded, a failure ends the episode with
its value kept, and a resumed run takes the recorded stages instead of redoing them."""

import pytest

from zerodex.execution import pipeline as pl
from zerodex.execution.errors import ExecutionError
from zerodex.execution.stage_store import StageStore
from zerodex.execution.stages import STAGES, StageFailure


@pytest.fixture
def fake_stages(monkeypatch):
    calls = []

    def stage(name, fail=None):
        def run(*args, **kwargs):
            calls.append(name)
            if fail == name:
                return pl._Outcome({"partial": name}, {"note": "x"}, StageFailure(name, "because", "it failed"))
            return {"value": name}, {"summary": name}
        return run

    def install(fail=None):
        monkeypatch.setattr(pl, "_capture", lambda env, root, folder="capture": stage("observation" if folder != "capture" else "capture", fail)())
        for name in ("ground", "trajectory", "grasps", "motion", "execute"):
            monkeypatch.setattr(pl, f"_{name}", stage({"ground": "grounding", "execute": "execution"}.get(name, name), fail))
        return calls

    return install


def test_every_stage_runs_in_order_and_is_recorded(tmp_path, fake_stages):
    calls = fake_stages()
    report = pl.run_single_step(object(), object(), tmp_path)
    assert calls == list(STAGES) and report.completed and report.failure is None
    assert StageStore(tmp_path).completed() == STAGES
    assert report.values["motion"] == {"value": "motion"}
    assert report.to_json()["stages_done"] == list(STAGES)


def test_a_failing_stage_ends_the_episode_and_keeps_what_it_made(tmp_path, fake_stages):
    calls = fake_stages(fail="motion")
    seen = []
    report = pl.run_single_step(object(), object(), tmp_path, progress=lambda s, st: seen.append((s, st)))
    assert calls == ["capture", "grounding", "trajectory", "grasps", "motion"]
    assert not report.completed and report.failure.code == "motion_infeasible:because"
    assert report.failed_value == {"partial": "motion"} and "motion" not in report.values
    assert ("motion", "failed") in seen
    store = StageStore(tmp_path)
    assert store.completed() == ("capture", "grounding", "trajectory", "grasps")
    assert (tmp_path / "stages" / "04_motion.failed.json").is_file()


def test_resume_takes_recorded_stages_and_redoes_the_failed_one(tmp_path, fake_stages):
    fake_stages(fail="motion")
    pl.run_single_step(object(), object(), tmp_path)
    calls = fake_stages()
    calls.clear()
    report = pl.run_single_step(object(), object(), tmp_path, resume=True)
    assert calls == ["motion", "execution", "observation"]
    assert report.resumed == ("capture", "grounding", "trajectory", "grasps") and report.completed


def test_a_fresh_run_forgets_earlier_records(tmp_path, fake_stages):
    fake_stages()
    pl.run_single_step(object(), object(), tmp_path)
    calls = fake_stages(fail="capture")
    calls.clear()
    report = pl.run_single_step(object(), object(), tmp_path)
    assert calls == ["capture"] and report.failure.stage == "capture"
    assert StageStore(tmp_path).completed() == ()


def test_resume_after_execution_without_observation_is_refused(tmp_path, fake_stages):
    fake_stages(fail="observation")
    pl.run_single_step(object(), object(), tmp_path)
    with pytest.raises(ExecutionError, match="cannot be resumed"):
        pl.run_single_step(object(), object(), tmp_path, resume=True)


def test_settings_are_checked():
    with pytest.raises(ExecutionError, match="grasp_method"):
        pl.PipelineSettings(grasp_method="magic")
    with pytest.raises(ExecutionError, match="grounding_method"):
        pl.PipelineSettings(grounding_method="lidar")
