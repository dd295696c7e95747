"""The one async interface every VLM backend implements (Gemini, OpenAI-compatible, simulated).

A backend subclasses `VLMBackend` and implements a single coroutine:

    async def respond(self, query: VLMQuery) -> VLMReply

returning the parsed answer (an instance of `query.answer_type`) and what it cost (raw text,
tokens, retries, re-asks, cache hit). Everything else is provided here and must not be
overridden by backends:

    await backend.ask(query) -> VLMAnswer               one query
    await backend.ask_reply(query) -> VLMReply          the same, with the reply's bookkeeping
    await backend.ask_many(queries, concurrency=None, return_errors=False) -> list[...]
                                                        concurrent, answers in query order
    backend.ask_sync(query) / backend.ask_many_sync(queries)   for synchronous callers
    await backend.aclose()

`ask` caps concurrency (`max_concurrency` per backend, shared by all callers on one event
loop), checks the answer against the query (`query.answer_problems`; a misfit becomes
`VLMAnswerError`), turns any untyped exception escaping `respond` into `VLMBackendError`, and
appends one `CallRecord` per call to the backend's `call_log` when one is attached.

`name` is the backend family ("gemini", "openai", "sim", ...), `model` the model identifier;
`settings()` returns the generation settings that change answers (temperature, thinking budget,
noise profile and seed, ...) and feeds the response cache's key. Neither may contain secrets.
"""

from __future__ import annotations

import asyncio
import time
import weakref
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from zerodex.vlm.calllog import CallLog, CallRecord
from zerodex.vlm.errors import VLMAnswerError, VLMBackendError, VLMError
from zerodex.vlm.queries import VLMAnswer, VLMQuery


@dataclass(frozen=True)
class VLMReply:
    """A backend's reply to one query: the parsed answer and what it took to get it."""

    answer: VLMAnswer
    raw_text: str | None = None
    tokens_in: int | None = None
    tokens_out: int | None = None
    retries: int = 0
    reasks: int = 0
    cache_hit: bool = False


class VLMBackend(ABC):
    """Base class of all backends; see the module docstring for the contract."""

    #: Backend family, e.g. "gemini", "openai", "sim". Subclasses set it.
    name: ClassVar[str] = "backend"

    def __init__(self, *, model: str, max_concurrency: int = 8, call_log: CallLog | None = None) -> None:
        if max_concurrency < 1:
            raise VLMError(f"{self.name}: max_concurrency must be >= 1, got {max_concurrency}")
        self.model = model
        self.max_concurrency = int(max_concurrency)
        self.call_log = call_log
        self._semaphores: weakref.WeakKeyDictionary[asyncio.AbstractEventLoop, asyncio.Semaphore] = (
            weakref.WeakKeyDictionary()
        )

    # ---- what a backend implements ---------------------------------------------------------

    @abstractmethod
    async def respond(self, query: VLMQuery) -> VLMReply:
        """Answer one query. Raise only `VLMError`s."""

    def settings(self) -> dict[str, Any]:
        """Generation settings that change answers (JSON-serializable, no secrets)."""
        return {}

    async def aclose(self) -> None:
        """Release network clients; the default has nothing to release."""

    # ---- what callers use ------------------------------------------------------------------

    async def ask(self, query: VLMQuery) -> VLMAnswer:
        """Answer one query (see the module docstring)."""
        return (await self.ask_reply(query)).answer

    async def ask_reply(self, query: VLMQuery) -> VLMReply:
        """Answer one query and return the full reply (tokens, retries, cache hit)."""
        async with self._semaphore():
            start = time.perf_counter()
            try:
                reply = await self.respond(query)
                if not isinstance(reply, VLMReply):
                    raise VLMBackendError(
                        f"{self.name}: respond() returned {type(reply).__name__}, not a VLMReply", backend=self.name
                    )
                problems = query.answer_problems(reply.answer)
                if problems:
                    raise VLMAnswerError(
                        f"{self.name} {query.kind} answer does not fit the query: " + "; ".join(problems),
                        raw_text=reply.raw_text,
                        kind=query.kind,
                        problems=tuple(problems),
                    )
            except VLMError as exc:
                self._log(query, time.perf_counter() - start, None, exc)
                raise
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # an untyped failure inside a backend: report it typed
                err = VLMBackendError(f"{self.name}: unexpected {type(exc).__name__}: {exc}", backend=self.name)
                self._log(query, time.perf_counter() - start, None, err)
                raise err from exc
            self._log(query, time.perf_counter() - start, reply, None)
            return reply

    async def ask_many(
        self,
        queries: Sequence[VLMQuery],
        *,
        concurrency: int | None = None,
        return_errors: bool = False,
    ) -> list[Any]:
        """Answer `queries` concurrently (at most min(concurrency, max_concurrency) in flight).

        Answers come back in query order. With `return_errors=True` a failed query yields its
        `VLMError` in its slot instead of raising the first failure.
        """
        if concurrency is not None and concurrency < 1:
            raise VLMError(f"{self.name}: concurrency must be >= 1, got {concurrency}")
        limit = asyncio.Semaphore(concurrency or len(queries) or 1)

        async def one(q: VLMQuery) -> Any:
            async with limit:
                try:
                    return await self.ask(q)
                except VLMError as exc:
                    if return_errors:
                        return exc
                    raise

        return list(await asyncio.gather(*(one(q) for q in queries)))

    def ask_sync(self, query: VLMQuery) -> VLMAnswer:
        """`ask` for synchronous code (runs its own event loop; not from inside a running loop)."""
        return asyncio.run(self._then_close(self.ask(query)))

    def ask_many_sync(self, queries: Sequence[VLMQuery], **kwargs: Any) -> list[Any]:
        """`ask_many` for synchronous code."""
        return asyncio.run(self._then_close(self.ask_many(queries, **kwargs)))

    # ---- internals -------------------------------------------------------------------------

    async def _then_close(self, coro: Any) -> Any:
        try:
            return await coro
        finally:
            await self.aclose()

    def _semaphore(self) -> asyncio.Semaphore:
        loop = asyncio.get_running_loop()
        sem = self._semaphores.get(loop)
        if sem is None:
            sem = asyncio.Semaphore(self.max_concurrency)
            self._semaphores[loop] = sem
        return sem

    def _log(self, query: VLMQuery, latency_s: float, reply: VLMReply | None, error: VLMError | None) -> None:
        if self.call_log is None:
            return
        self.call_log.append(
            CallRecord(
                backend=self.name,
                model=self.model,
                kind=query.kind,
                views=list(query.view_names),
                latency_s=latency_s,
                tokens_in=reply.tokens_in if reply else None,
                tokens_out=reply.tokens_out if reply else None,
                retries=reply.retries if reply else getattr(error, "retries", 0),
                reasks=reply.reasks if reply else 0,
                cache_hit=reply.cache_hit if reply else False,
                ok=error is None,
                error=None if error is None else f"{type(error).__name__}: {error}",
            )
        )
