"""A backend wrapper that adds a fixed simulated latency to every call of another backend.

`LatencyBackend(inner, latency_s)` answers each query by sleeping `latency_s` seconds
(asyncio.sleep, so concurrent calls overlap as real network calls do) and then asking `inner`
(its `respond`, so the inner backend's own concurrency cap and call log are not involved).
It models a server with a constant response time and unlimited parallelism; the wrapper's own
`max_concurrency` is the client-side cap. `zerodex bench vlm` and `zerodex bench grounding` use
it to time the orchestration (the simulated VLM's own optional latency model sleeps in its
`respond` and does not go through this wrapper).
"""

from __future__ import annotations

import asyncio
from typing import Any

from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.queries import VLMQuery


class LatencyBackend(VLMBackend):
    """`inner` with `latency_s` seconds added to every call (name and model are the inner's)."""

    def __init__(self, inner: VLMBackend, latency_s: float, *, max_concurrency: int | None = None, call_log: CallLog | None = None) -> None:
        if not latency_s >= 0.0:
            raise VLMConfigError(f"LatencyBackend: latency_s must be >= 0, got {latency_s}")
        super().__init__(model=inner.model, max_concurrency=max_concurrency or inner.max_concurrency, call_log=call_log)
        self.inner = inner
        self.latency_s = float(latency_s)
        self.name = inner.name  # type: ignore[misc]

    async def respond(self, query: VLMQuery) -> VLMReply:
        await asyncio.sleep(self.latency_s)
        return await self.inner.respond(query)

    def settings(self) -> dict[str, Any]:
        return self.inner.settings()

    async def aclose(self) -> None:
        await self.inner.aclose()
