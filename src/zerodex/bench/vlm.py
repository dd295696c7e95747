"""The VLM orchestration benchmark: how much time our VLM layer adds on top of a model's latency.

No real VLM is involved: the model is simulated by a fixed latency. Two modes:
- "loopback" (default): the real `OpenAICompatBackend` (and the real openai client) against the
  loopback stub server (`zerodex.vlm.stub_server`, in a child process so it does not compete for
  our interpreter lock), which sleeps `latency_s` before answering each request with a valid
  JSON answer. Measured: prompt rendering, PNG encoding of a
  320x240 image, the HTTP round trip on 127.0.0.1, parsing and validation, the concurrency cap.
- "wrapper": `LatencyBackend(latency_s)` around a trivial deterministic backend (every target
  at the image centre), which measures only the asyncio orchestration.
`queries` view-points queries (one target each, distinct seeded smooth synthetic images) go through
`ask_many(concurrency=...)` with the response cache off. Reported: the wall time of the whole
batch, and the overhead per call = mean over calls of (call latency - latency_s), each call's
latency as the call log records it (from entering the concurrency cap to the parsed answer).
The ideal wall time is ceil(queries / concurrency) * latency_s.
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass

import numpy as np
from rich.table import Table

from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.latency import LatencyBackend
from zerodex.vlm.queries import (
    LocatedPoint,
    PointsAnswer,
    PointTarget,
    QueryImage,
    ViewPointsQuery,
    VLMQuery,
)

MODES = ("loopback", "wrapper")
IMAGE_SIZE_PX = (320, 240)


@dataclass(frozen=True)
class VLMBenchReport:
    mode: str
    queries: int
    concurrency: int
    latency_s: float
    wall_s: float
    ideal_wall_s: float
    overhead_ms_per_call: float
    calls_ok: int

    def to_json(self) -> dict[str, object]:
        """The benchmark's JSON object (the keys `zerodex bench vlm --json` promises)."""
        return {
            "queries": self.queries,
            "concurrency": self.concurrency,
            "latency_s": self.latency_s,
            "wall_s": round(self.wall_s, 4),
            "overhead_ms_per_call": round(self.overhead_ms_per_call, 3),
        }


class CentreBackend(VLMBackend):
    """Trivial deterministic backend for the wrapper mode: every target at the image centre."""

    name = "centre"

    def __init__(self) -> None:
        super().__init__(model="centre", max_concurrency=1_000_000)

    async def respond(self, query: VLMQuery) -> VLMReply:
        assert isinstance(query, ViewPointsQuery)
        return VLMReply(PointsAnswer(points=[LocatedPoint(name=t.name, point=[500.0, 500.0]) for t in query.targets]))


def bench_queries(count: int, seed: int = 0) -> list[ViewPointsQuery]:
    """`count` view-points queries on distinct seeded 320x240 images, one target each."""
    rng = np.random.default_rng(seed)
    w, h = IMAGE_SIZE_PX
    out = []
    for i in range(count):
        img = _synthetic_image(rng, w, h)
        target = PointTarget(name=f"p{i}", step_index=0, label="GRASP", description=f"the marked spot number {i}")
        out.append(ViewPointsQuery(instruction="benchmark", images=(QueryImage(f"cam{i % 5}", img),), targets=(target,), reference_view="ref"))
    return out


def _synthetic_image(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """A smooth seeded image (gradient, a few flat boxes, mild noise): compresses like a photo of a table,
    unlike uniform noise."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = rng.uniform(60, 200, size=3).astype(np.float32)
    img = base + 0.15 * (xx[..., None] - w / 2) + 0.1 * (yy[..., None] - h / 2)
    for _ in range(4):
        x0, y0 = int(rng.integers(0, w - 40)), int(rng.integers(0, h - 40))
        img[y0 : y0 + int(rng.integers(15, 40)), x0 : x0 + int(rng.integers(15, 40))] = rng.uniform(0, 255, size=3)
    img += rng.normal(0.0, 2.0, size=img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def run_vlm_bench(
    queries: int = 40, concurrency: int = 8, latency_s: float = 0.5, mode: str = "loopback", seed: int = 0
) -> VLMBenchReport:
    """Run the benchmark (see the module docstring)."""
    if mode not in MODES:
        from zerodex.vlm.errors import VLMConfigError

        raise VLMConfigError(f"bench vlm: mode must be one of {list(MODES)}, got {mode!r}")
    qs = bench_queries(queries, seed)
    log = CallLog()
    if mode == "wrapper":
        backend: VLMBackend = LatencyBackend(CentreBackend(), latency_s, max_concurrency=concurrency, call_log=log)
        wall_s = _timed_batch(backend, qs, concurrency)
    else:
        from zerodex.vlm.openai_compat import OpenAICompatBackend
        from zerodex.vlm.reliability import RetryPolicy
        from zerodex.vlm.stub_server import serve_points_echo_in_subprocess

        url, stop = serve_points_echo_in_subprocess(latency_s)
        try:
            backend = OpenAICompatBackend(
                model="stub-vlm",
                base_url=url + "/v1",
                api_key="bench-no-key",
                adapter="yx1000",
                timeout_s=max(10.0, 4 * latency_s),
                retry=RetryPolicy(max_retries=0),
                max_concurrency=concurrency,
                call_log=log,
            )
            wall_s = _timed_batch(backend, qs, concurrency)
        finally:
            stop()
    records = log.records
    overhead = [r.latency_s - latency_s for r in records if r.ok]
    return VLMBenchReport(
        mode=mode,
        queries=queries,
        concurrency=concurrency,
        latency_s=latency_s,
        wall_s=wall_s,
        ideal_wall_s=math.ceil(queries / concurrency) * latency_s,
        overhead_ms_per_call=1000.0 * (sum(overhead) / len(overhead)) if overhead else float("nan"),
        calls_ok=sum(r.ok for r in records),
    )


def _timed_batch(backend: VLMBackend, qs: list[ViewPointsQuery], concurrency: int) -> float:
    async def go() -> float:
        start = time.perf_counter()
        try:
            await backend.ask_many(qs, concurrency=concurrency)
            return time.perf_counter() - start
        finally:
            await backend.aclose()

    return asyncio.run(go())


def report_table(report: VLMBenchReport) -> Table:
    table = Table(title=f"VLM orchestration ({report.mode}; the VLM is simulated by a fixed {report.latency_s:g} s latency)")
    for col in ("mode", "queries", "concurrency", "latency s", "ideal wall s", "wall s", "overhead ms/call", "calls ok"):
        table.add_column(col, justify="right")
    table.add_row(
        report.mode,
        str(report.queries),
        str(report.concurrency),
        f"{report.latency_s:g}",
        f"{report.ideal_wall_s:.3f}",
        f"{report.wall_s:.3f}",
        f"{report.overhead_ms_per_call:.2f}",
        str(report.calls_ok),
    )
    return table


def summary_line(report: VLMBenchReport) -> str:
    return (
        f"{report.queries} queries at concurrency {report.concurrency} with {report.latency_s:g} s simulated latency: "
        f"{report.wall_s:.2f} s wall (ideal {report.ideal_wall_s:.2f} s), {report.overhead_ms_per_call:.1f} ms overhead per call ({report.mode})"
    )
