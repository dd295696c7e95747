"""LatencyBackend: a fixed delay per call around any backend, overlapping across concurrent calls."""

from __future__ import annotations

import asyncio

import pytest

from tests.vlm.helpers import view_points_query
from tests.vlm.test_backend import Probe
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.latency import LatencyBackend


def test_wraps_inner_answers_name_model_and_settings():
    inner = Probe()
    wrapped = LatencyBackend(inner, 0.0)
    answer = wrapped.ask_sync(view_points_query("abc"))
    assert answer.points[0].point == [3.0, 1.0]
    assert (wrapped.name, wrapped.model, wrapped.settings()) == ("probe", "probe-1", {})


def test_delays_overlap_up_to_the_wrappers_cap():
    inner = Probe(max_concurrency=1)  # the inner cap is bypassed: the wrapper calls respond()
    log = CallLog()
    wrapped = LatencyBackend(inner, 0.02, max_concurrency=4, call_log=log)
    wrapped.ask_many_sync([view_points_query(f"v{i}") for i in range(8)])
    assert inner.max_in_flight <= 4
    assert len(log) == 8 and all(r.latency_s >= 0.02 for r in log.records)


def test_sleep_is_asyncio_sleep_of_the_given_latency(monkeypatch):
    slept: list[float] = []
    real_sleep = asyncio.sleep

    async def fake_sleep(s, *a, **k):
        slept.append(s)
        await real_sleep(0)

    monkeypatch.setattr("zerodex.vlm.latency.asyncio.sleep", fake_sleep)
    LatencyBackend(Probe(), 0.5).ask_many_sync([view_points_query(f"v{i}") for i in range(3)])
    assert slept.count(0.5) == 3


def test_negative_latency_is_rejected():
    with pytest.raises(VLMConfigError):
        LatencyBackend(Probe(), -1.0)
