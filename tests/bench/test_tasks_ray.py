"""The task benchmark's Ray executor on a local Ray cluster, one real episode (the RGB-D baseline on
cluttered_precise_pick_place seed 1, which ends at its trajectory stage in a few seconds), against
the same episode run in this process."""

import json

import ray
from typer.testing import CliRunner

from zerodex.bench import tasks
from zerodex.cli.app import app


def test_an_episode_sent_to_a_local_ray_cluster_ends_as_it_does_here(tmp_path):
    args = ["bench", "tasks", "--json", "--episodes", "1", "--first-seed", "1", "--scenarios",
            "cluttered_precise_pick_place", "--arms", "rgbd_stereo:5", "--workers", "1"]
    result = CliRunner().invoke(app, [*args, "--executor", "ray", "--runs-dir", str(tmp_path / "ray")])
    assert result.exit_code == 0, result.output
    assert not ray.is_initialized()  # the local cluster it started is shut down
    doc = json.loads(result.stdout)
    (line,) = doc["episodes"]
    assert doc["vlm"].startswith("simulated VLM") and not line["failure_key"].startswith("crash")
    episode = json.loads((tmp_path / "ray" / "cluttered_precise_pick_place-rgbd_stereo-5v-1" / "episode.json").read_text())
    assert episode["seed"] == 1 and episode["failure_key"] == line["failure_key"]

    here = tasks._episode({**tasks.episode_jobs(tasks.TaskBenchSettings(
        scenarios=("cluttered_precise_pick_place",), seeds=(1,), arms=(("rgbd_stereo", 5),)))[0],
        "run_dir": str(tmp_path / "here")})
    assert (here["success"], here["failure_key"]) == (line["success"], line["failure_key"])


def test_a_crashed_episode_keeps_its_identity_and_names_the_exception():
    job = {"scenario": "hammer", "seed": 3, "grounding": "ours", "views": 5, "run_dir": "/tmp/x"}
    doc = tasks.crashed_episode(job, MemoryError("worker died"))
    assert (doc["scenario"], doc["seed"], doc["success"], doc["failure_key"]) == ("hammer", 3, False, "crash:MemoryError")
    assert tasks.episode_line(doc)["method"] == "ours" and doc["detail"] == "worker died"
