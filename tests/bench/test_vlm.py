"""`zerodex bench vlm`: both modes run every query and report the promised JSON keys."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from zerodex.bench.vlm import bench_queries, run_vlm_bench
from zerodex.cli.app import app
from zerodex.vlm.errors import VLMConfigError


def test_wrapper_mode_runs_every_query():
    report = run_vlm_bench(queries=12, concurrency=4, latency_s=0.01, mode="wrapper")
    assert report.calls_ok == 12 and report.ideal_wall_s == pytest.approx(0.03)
    assert report.wall_s > 0 and report.overhead_ms_per_call >= 0


def test_loopback_mode_goes_through_the_openai_client_and_stub():
    report = run_vlm_bench(queries=6, concurrency=3, latency_s=0.0, mode="loopback")
    assert report.calls_ok == 6


def test_json_output_has_exactly_the_promised_keys():
    result = CliRunner().invoke(app, ["bench", "vlm", "--json", "--queries", "4", "--concurrency", "2", "--latency-s", "0.01", "--mode", "wrapper"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert set(doc) == {"queries", "concurrency", "latency_s", "wall_s", "overhead_ms_per_call"}
    assert (doc["queries"], doc["concurrency"], doc["latency_s"]) == (4, 2, 0.01)


def test_queries_are_seeded_and_distinct():
    a, b = bench_queries(3, seed=1), bench_queries(3, seed=1)
    assert [q.images[0].sha256() for q in a] == [q.images[0].sha256() for q in b]
    assert len({q.images[0].sha256() for q in a}) == 3
    with pytest.raises(VLMConfigError):
        run_vlm_bench(queries=1, mode="carrier-pigeon")
