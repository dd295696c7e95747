"""The grounding benchmark: metric functions on closed-form cases, the wait clock, and the CLI's JSON shape."""

import asyncio
import json

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from zerodex.bench import grounding_runner, grounding_tables, wait_clock
from zerodex.bench.view_sets import view_sets
from zerodex.bench.metrics import (
    collision_free,
    fraction,
    mean_or_none,
    median_or_none,
    placement_penetration_m,
    point_error_m,
    region_accuracy,
    wall_at_latency,
)
from zerodex.cli.app import app
from zerodex.errors import ZeroDexError
from zerodex.grounding.refinement import PlacedShape, SceneGeometry
from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.queries import (
    LocatedPoint,
    PointsAnswer,
    PointTarget,
    QueryImage,
    ViewPointsQuery,
)

SCENARIO = "cluttered_precise_pick_place"


def test_point_error_is_euclidean_and_none_for_a_failed_point():
    assert point_error_m(np.array([0.03, 0.04, 0.0]), np.zeros(3)) == pytest.approx(0.05)
    assert point_error_m(None, np.zeros(3)) is None


def test_summaries_skip_missing_values():
    assert mean_or_none([0.01, None, 0.03]) == pytest.approx(0.02)
    assert median_or_none([0.05, 0.01, None, 0.02]) == pytest.approx(0.02)
    assert mean_or_none([None]) is None and median_or_none([]) is None
    assert fraction([True, False, True, True]) == pytest.approx(0.75)
    assert fraction([]) is None


def test_region_accuracy_of_the_upper_half_of_a_cube():
    verts = np.array([[x, y, z] for x in (0.0, 0.1) for y in (0.0, 0.1) for z in (0.0, 0.1)])
    on_part = verts[:, 2] > 0.05  # the "part" is the top face
    top = np.flatnonzero(on_part)
    dist, frac = region_accuracy(top, verts, on_part, np.array([0.05, 0.05, 0.1]))
    assert dist == pytest.approx(0.0, abs=1e-12) and frac == 1.0
    # the whole cube: centroid 5 cm below the top face's centre, half of the vertices on the part
    dist, frac = region_accuracy(np.arange(8), verts, on_part, np.array([0.05, 0.05, 0.1]))
    assert dist == pytest.approx(0.05) and frac == 0.5
    with pytest.raises(ValueError):
        region_accuracy([], verts, on_part, np.zeros(3))


def test_placement_penetration_of_a_box_into_the_table():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    shape = PlacedShape.from_mesh(box, anchor="bottom_centre")
    scene = SceneGeometry((), table_height_m=0.75)
    assert placement_penetration_m(shape, np.array([0.0, 0.0, 0.76]), scene) == pytest.approx(0.0)
    sunk = placement_penetration_m(shape, np.array([0.0, 0.0, 0.73]), scene)
    assert sunk == pytest.approx(0.02, abs=1e-9)
    assert collision_free(0.0005) and not collision_free(sunk)


def test_wall_at_latency_scales_only_the_waiting():
    # three rounds at 0.2 s each (0.6 s waiting) and 0.3 s of computation
    assert wall_at_latency(0.9, 0.6, 0.2) == pytest.approx(3.3)
    assert wall_at_latency(0.9, 0.6, 0.2, latency_s=0.2) == pytest.approx(0.9)
    with pytest.raises(ValueError):
        wall_at_latency(0.5, 0.6, 0.2)
    with pytest.raises(ValueError):
        wall_at_latency(0.5, 0.1, 0.0)


class _FakeTime:
    def __init__(self) -> None:
        self.t = 0.0

    def perf_counter(self) -> float:
        return self.t


class _GatedBackend(VLMBackend):
    """Answers every query once the test opens the gate (so calls overlap as the test decides)."""

    name = "gated"

    def __init__(self) -> None:
        super().__init__(model="gated", max_concurrency=8)
        self.gate: asyncio.Event | None = None

    async def respond(self, query):
        assert self.gate is not None
        await self.gate.wait()
        return VLMReply(answer=PointsAnswer(points=[LocatedPoint(name="p", point=[500.0, 500.0])]), raw_text="{}")


def _query() -> ViewPointsQuery:
    image = QueryImage("cam", pixels=np.zeros((24, 32, 3), dtype=np.uint8))
    return ViewPointsQuery(instruction="x", images=(image,), targets=(PointTarget(name="p", step_index=0, label="GRASP", description="d"),), reference_view="ref")


def test_wait_clock_counts_overlapping_calls_once_and_not_the_computation(monkeypatch):
    fake = _FakeTime()
    monkeypatch.setattr(wait_clock, "time", fake)
    inner = _GatedBackend()
    clock = wait_clock.WaitClock(inner)

    async def scenario() -> None:
        inner.gate = asyncio.Event()
        batch = asyncio.ensure_future(clock.ask_many([_query(), _query(), _query()]))
        for _ in range(5):
            await asyncio.sleep(0)  # let all three calls enter respond()
        fake.t += 2.0  # one round of latency
        inner.gate.set()
        await batch
        fake.t += 10.0  # computation between rounds: not waiting
        inner.gate = asyncio.Event()
        single = asyncio.ensure_future(clock.ask(_query()))
        await asyncio.sleep(0)
        fake.t += 1.5
        inner.gate.set()
        await single

    asyncio.run(scenario())
    assert clock.waiting_s == pytest.approx(3.5)


def test_a_keypoint_fails_without_a_point_or_beyond_5_cm():
    from zerodex.bench.grounding_scoring import Sample

    s = Sample("ours", 3, False, "x", 0, "pick")
    s.keypoint_errors = (("GRASP", 0.01), ("WAYPOINT", None), ("FUNCTIONAL_TIP", 0.07), ("APPLY_ACTION", 0.05))
    assert (s.keypoints_scored, s.keypoints_failed, s.keypoints_gross) == (4, 2, 1)


def test_view_sets_are_named_subsets_of_the_five_camera_rig():
    sets = view_sets([2, 3, 5])
    assert sets[2] == ("front_left", "left")
    assert sets[3] == ("front_left", "front_right", "left")
    assert len(sets[5]) == 5 and set(sets[3]) <= set(sets[5])
    with pytest.raises(ZeroDexError, match="2 to 5"):
        view_sets([1])


def test_an_empty_views_list_is_refused_before_any_episode_runs():
    with pytest.raises(ZeroDexError, match="--views needs at least one view count"):
        grounding_runner.run_grounding_bench(scenarios=["throw_away_trash"], episodes=1, views=[], timed_episodes=0)


@pytest.mark.slow
def test_cli_json_has_the_promised_shape():
    args = ["bench", "grounding", "--json", "--episodes", "1", "--scenarios", SCENARIO, "--views", "3",
            "--latency-s", "0.01", "--timed-episodes", "1"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    obj = json.loads(result.stdout)
    assert obj["vlm"] == "sim:default" and obj["episodes"] == 1
    rows = obj["results"]
    assert {(r["method"], r["views"], r["refine"]) for r in rows} == {
        ("rgbd_stereo", 1, False), ("rgbd_exact", 1, False), ("ours", 3, False), ("ours", 3, True),
        ("ours_mesh_aware", 3, False), ("ours_mesh_aware", 3, True),
    }
    assert {r["scenario"] for r in rows} == {"all", SCENARIO}
    for r in rows:
        assert tuple(r) == grounding_tables.ROW_KEYS
        assert r["L_apply_cm_mean"] is None  # a pick task has no apply point
        for key in ("vlm_calls_per_subtask", "sequential_s_per_subtask", "triangulation_accepted_frac"):
            assert isinstance(r[key], float)
        assert r["wall_s_per_subtask"] is not None and r["wall_s_per_subtask"] > 0
    ours = next(r for r in rows if r["method"] == "ours" and r["refine"] and r["scenario"] == "all")
    assert ours["vlm_calls_per_subtask"] >= 4  # plan + 3 views' points at least
    assert ours["sequential_s_per_subtask"] == pytest.approx(ours["vlm_calls_per_subtask"])
    # two or more rounds of 1 s each (the computation between rounds depends on the machine's load,
    # so the comparison with calls one after another is left to the benchmark itself)
    assert ours["wall_s_per_subtask"] >= 2.0
    for r in rows:
        assert 0.0 <= r["keypoint_failure_frac"] <= 1.0 and 0.0 <= r["gross_error_frac"] <= r["keypoint_failure_frac"]
    mesh = next(r for r in rows if r["method"] == "ours_mesh_aware" and r["refine"] and r["scenario"] == "all")
    assert mesh["vlm_calls_per_subtask"] == ours["vlm_calls_per_subtask"]  # the same run, re-estimated
    labels = {(r["label"], r["target"]) for r in obj["mesh_aware"]["by_label"]}
    assert ("GRASP", "grasp") in labels
    assert {f["label"] for f in obj["noise_floor"]["by_label"]} >= {"GRASP", "WAYPOINT"}
    assert obj["setup"]["seeds"].startswith("0..0")
    base = next(r for r in rows if r["method"] == "rgbd_stereo" and r["scenario"] == "all")
    assert base["vlm_calls_per_subtask"] == 2.0
    # only the default affordance variant runs unless --compare-affordance asks for both
    assert {a["mode"] for a in obj["affordance"]} == {obj["setup"]["default_affordance"]}
    assert obj["setup"]["affordance_variants"] == [obj["setup"]["default_affordance"]]
    assert obj["setup"]["view_sets"]["3"] == ["front_left", "front_right", "left"]


def test_jobs_below_one_are_refused_before_any_episode_runs():
    with pytest.raises(ZeroDexError, match="--jobs must be at least 1"):
        grounding_runner.run_grounding_bench(scenarios=["throw_away_trash"], episodes=1, views=[3], timed_episodes=0, jobs=0)


@pytest.mark.slow
def test_parallel_episodes_give_the_same_samples_in_the_same_order():
    kwargs = {"scenarios": [SCENARIO], "episodes": 2, "views": [3], "timed_episodes": 0}
    one = grounding_runner.run_grounding_bench(**kwargs, jobs=1)
    two = grounding_runner.run_grounding_bench(**kwargs, jobs=2)

    def key(report):
        return [(s.method, s.seed, s.refine, s.grasp_err_m, s.place_err_m, s.keypoint_errors) for s in report.samples]

    assert key(one) == key(two)
    assert [s.seed for s in two.samples] == sorted(s.seed for s in two.samples)
