"""The long-horizon benchmark's bookkeeping: rows from episode results, and the episode loop's order."""

from pathlib import Path

import pytest

import zerodex.bench.long_horizon as lh
from zerodex.bench.long_horizon import EpisodeResult, aggregate, run_long_horizon_bench


def _episode(seed, success, per_position, confusion, errors=0, retries=0, replans=0, outcome="done", wall_s=10.0):
    return EpisodeResult("organize_objects", seed, False, outcome, success, retries, replans, len(confusion),
                         per_position, confusion, errors, [], wall_s)


def test_aggregate_counts_steps_decisions_and_recovery():
    rs = [
        _episode(0, True, [(0, True), (1, True)], [("succeeded", "continue"), ("succeeded", "done")], wall_s=20.0),
        # a false success on the first step, caught (the loop retried), then done
        _episode(1, True, [(0, True), (1, True)],
                 [("failed", "retry"), ("succeeded", "continue"), ("succeeded", "done")], errors=1, retries=1, wall_s=40.0),
        _episode(2, False, [(0, False)], [("failed", "retry")] * 5, retries=4, outcome="retry_budget_exhausted", wall_s=60.0),
    ]
    (row,) = aggregate(rs)
    assert row["episodes"] == 3
    assert row["step_success"] == [[2, 3], [2, 2]]
    assert row["end_to_end_success_frac"] == pytest.approx(2 / 3)
    assert row["retries_mean"] == pytest.approx(5 / 3)
    assert row["decisions_confusion"] == {"succeeded": {"continue": 2, "done": 2}, "failed": {"retry": 6}}
    assert row["verifier_errors"] == 1
    assert row["recovered_after_verifier_error_frac"] == 1.0
    assert row["outcomes"] == {"done": 2, "retry_budget_exhausted": 1}
    assert row["wall_s_per_episode"] == pytest.approx(40.0)


def test_aggregate_without_verifier_errors_has_no_recovery_fraction():
    (row,) = aggregate([_episode(0, True, [(0, True)], [("succeeded", "done")])])
    assert row["recovered_after_verifier_error_frac"] is None


def test_bench_runs_every_scenario_and_seed_in_order(monkeypatch, tmp_path):
    calls = []

    def fake(scenario, seed, perturb, run_dir, profile="long_horizon", views=5, on_event=None):
        calls.append((scenario, seed, Path(run_dir).name, profile))
        return EpisodeResult(scenario, seed, perturb, "done", seed % 2 == 0, 0, 0, 1, [(0, seed % 2 == 0)],
                             [("succeeded", "done")], 0, [], 1.0)

    monkeypatch.setattr(lh, "run_episode", fake)
    seen = []
    doc = run_long_horizon_bench(("organize_objects", "cooking"), (3, 4), True, tmp_path, "long_horizon",
                                 progress=lambda done, total: seen.append((done, total)))
    assert [c[:3] for c in calls] == [("organize_objects", 3, "organize_objects_3_perturb"),
                                      ("organize_objects", 4, "organize_objects_4_perturb"),
                                      ("cooking", 3, "cooking_3_perturb"), ("cooking", 4, "cooking_4_perturb")]
    assert seen[-1] == (4, 4)
    assert [r["scenario"] for r in doc["results"]] == ["organize_objects", "cooking"]
    assert all(r["end_to_end_success_frac"] == 0.5 for r in doc["results"])
    assert doc["vlm"].startswith("simulated VLM")
    with pytest.raises(ValueError, match="workers"):
        run_long_horizon_bench(("cooking",), (0,), False, tmp_path, workers=0)


def test_a_crashing_episode_is_counted_against_itself(monkeypatch, tmp_path):
    def fake(scenario, seed, perturb, run_dir, profile="long_horizon", views=5, on_event=None):
        if seed == 1:
            raise RuntimeError("boom")
        return EpisodeResult(scenario, seed, perturb, "done", True, 0, 0, 1, [(0, True)], [("succeeded", "done")], 0, [], 1.0)

    monkeypatch.setattr(lh, "run_episode", fake)
    doc = run_long_horizon_bench(("cooking",), (0, 1), False, tmp_path)
    (row,) = doc["results"]
    assert row["end_to_end_success_frac"] == 0.5 and row["outcomes"] == {"done": 1, "error": 1}
    assert doc["episodes"][1]["error"] == "RuntimeError: boom"
    assert row["errors"] == [{"seed": 1, "error": "RuntimeError: boom"}]  # in the --json rows too
