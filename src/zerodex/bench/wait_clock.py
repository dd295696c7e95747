"""`WaitClock`: a VLM backend wrapper that measures the time during which calls are in flight,
so that a run timed at a small latency can be stated at 1 s per call (`metrics.wall_at_latency`).
"""

from __future__ import annotations

import time
from typing import Any

from zerodex.vlm.backend import VLMBackend


class WaitClock(VLMBackend):
    """Wraps a backend and measures the time during which at least one call is in flight.

    `waiting_s` is the length of the union of the calls' intervals: the part of a run's wall time
    spent waiting on the VLM (latency, plus the simulated model's own answering time), as opposed
    to the pipeline's computation between rounds.
    """

    def __init__(self, inner: VLMBackend) -> None:
        super().__init__(model=inner.model, max_concurrency=inner.max_concurrency)
        self.inner = inner
        self.name = inner.name  # type: ignore[misc]
        self.waiting_s = 0.0
        self._in_flight = 0
        self._since = 0.0

    async def respond(self, query):  # type: ignore[override]
        if self._in_flight == 0:
            self._since = time.perf_counter()
        self._in_flight += 1
        try:
            return await self.inner.respond(query)
        finally:
            self._in_flight -= 1
            if self._in_flight == 0:
                self.waiting_s += time.perf_counter() - self._since

    def settings(self) -> dict[str, Any]:
        return self.inner.settings()

