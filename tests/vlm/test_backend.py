"""The backend interface: ask / ask_many, the concurrency cap, typed failures, the call log."""

from __future__ import annotations

import asyncio

import pytest

from tests.vlm.helpers import view_points_query
from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMAnswerError, VLMBackendError, VLMError, VLMQueryError
from zerodex.vlm.queries import LocatedPoint, PointsAnswer, ViewPointsQuery


class Probe(VLMBackend):
    """Answers each view-points query with its seed-dependent point; counts calls in flight."""

    name = "probe"

    def __init__(self, **kw) -> None:
        super().__init__(model="probe-1", **kw)
        self.in_flight = 0
        self.max_in_flight = 0
        self.mode = "ok"

    async def respond(self, query):
        self.in_flight += 1
        self.max_in_flight = max(self.max_in_flight, self.in_flight)
        try:
            for _ in range(3):
                await asyncio.sleep(0)
            if self.mode == "crash" or query.view == "crash":
                raise KeyError("boom")
            if self.mode == "typed" or query.view == "typed":
                raise VLMQueryError("typed failure")
            if self.mode == "misfit":
                return VLMReply(PointsAnswer(points=[]), raw_text="{}")
            if self.mode == "not-a-reply":
                return "hello"
            assert isinstance(query, ViewPointsQuery)
            return VLMReply(PointsAnswer(points=[LocatedPoint(name=t.name, point=[float(len(query.view)), 1.0]) for t in query.targets]), tokens_in=5)
        finally:
            self.in_flight -= 1


def test_ask_many_keeps_query_order_and_caps_concurrency():
    backend = Probe(max_concurrency=3)
    queries = [view_points_query(view="v" * (i + 1)) for i in range(10)]
    answers = backend.ask_many_sync(queries)
    assert [a.points[0].point[0] for a in answers] == [float(i + 1) for i in range(10)]
    assert backend.max_in_flight == 3
    backend2 = Probe(max_concurrency=8)
    backend2.ask_many_sync(queries, concurrency=2)
    assert backend2.max_in_flight == 2


def test_untyped_exception_becomes_backend_error():
    backend = Probe()
    backend.mode = "crash"
    with pytest.raises(VLMBackendError, match="unexpected KeyError"):
        backend.ask_sync(view_points_query())
    backend.mode = "not-a-reply"
    with pytest.raises(VLMBackendError, match="not a VLMReply"):
        backend.ask_sync(view_points_query())


def test_answer_that_does_not_fit_the_query_is_an_answer_error():
    backend = Probe()
    backend.mode = "misfit"
    with pytest.raises(VLMAnswerError, match="missing") as info:
        backend.ask_sync(view_points_query())
    assert info.value.raw_text == "{}"


def test_return_errors_puts_failures_in_their_slots():
    backend = Probe()
    queries = [view_points_query("ok"), view_points_query("typed"), view_points_query("crash")]
    out = backend.ask_many_sync(queries, return_errors=True)
    assert isinstance(out[0], PointsAnswer)
    assert isinstance(out[1], VLMQueryError) and isinstance(out[2], VLMBackendError)
    with pytest.raises(VLMError):
        backend.ask_many_sync(queries)


def test_every_call_is_logged(tmp_path):
    log = CallLog(tmp_path / "calls.jsonl")
    backend = Probe(call_log=log)
    backend.ask_many_sync([view_points_query("left"), view_points_query("typed")], return_errors=True)
    records = log.records
    assert sorted((r.kind, r.views[0], r.ok, r.tokens_in) for r in records) == [("view_points", "left", True, 5), ("view_points", "typed", False, None)]
    assert all(r.backend == "probe" and r.model == "probe-1" and r.latency_s >= 0 for r in records)
    assert "VLMQueryError" in next(r.error for r in records if not r.ok)
    assert len(CallLog.read(tmp_path / "calls.jsonl")) == 2


def test_bad_concurrency_is_rejected():
    with pytest.raises(VLMError):
        Probe(max_concurrency=0)
    with pytest.raises(VLMError):
        asyncio.run(Probe().ask_many([view_points_query()], concurrency=0))
