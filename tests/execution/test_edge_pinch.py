"""In physics: a wrapper overhanging the table's edge is pinched across its thickness and thrown into
the bin by the single-step pipeline's edge pinch (simulated VLM)."""

import pytest

from zerodex.bench.edge_pinch import place_over_edge
from zerodex.execution import PipelineSettings, run_single_step
from zerodex.sim.env import SimEnv
from zerodex.vlm.calllog import CallLog

SEED = 101  # a task benchmark tuning seed whose wrapper no grasp holds


@pytest.mark.slow
def test_the_edge_pinch_throws_an_overhanging_wrapper_into_the_bin(tmp_path):
    import zerodex.sim.sim_vlm  # noqa: F401  (registers the simulated VLM)
    from zerodex.vlm.factory import make_backend

    with SimEnv("throw_away_trash", SEED, views=3) as env:
        place_over_edge(env, "trash", 0.027, -0.03)  # as the slide to the edge leaves it on this seed
        backend = make_backend("sim", call_log=CallLog(tmp_path / "vlm_calls.jsonl"), truth=env.scene,
                               profile="default", seed=SEED)
        report = run_single_step(env, backend, tmp_path, None, PipelineSettings(grasp_method="edge_pinch", seed=SEED))
        evaluation = env.evaluate()
    assert report.completed, report.failure
    assert report.values["grasps"].method_used == "edge_pinch"
    assert report.values["motion"].grasp.method == "edge_pinch"
    assert report.execution.completed and "thumb_bend" in report.execution.detail  # held, the thumb pressing
    assert evaluation["success"]  # the simulator's judge: its centre in the bin's opening region
