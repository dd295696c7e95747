"""Reliability of remote calls: per-call timeout, retries with backoff and jitter, rate limits.

`call_with_retries` runs one request coroutine factory under `asyncio.wait_for(timeout_s)`
and, when the backend's classifier calls a failure retryable (HTTP 429, 408, 5xx, transport errors
and timeouts), waits and tries again, at most `RetryPolicy.max_retries` times. The wait before
retry k (k = 0, 1, ...) is min(max_delay_s, base_delay_s * 2**k) scaled by a factor drawn
uniformly in [1 - jitter, 1 + jitter] from a `random.Random(seed)` (seeded: same seed, same
delays), and never shorter than a server's Retry-After (capped by max_delay_s). A
`RateLimiter` caps requests per minute over a sliding 60 s window; every attempt, retries
included, takes a slot. Failures end as typed `VLMBackendError`s (`VLMRateLimitError`,
`VLMTransportError`, `VLMTimeoutError`) carrying the number of retries spent.
"""

from __future__ import annotations

import asyncio
import collections
import random
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import TypeVar

from zerodex.vlm.errors import (
    VLMBackendError,
    VLMConfigError,
    VLMError,
    VLMTimeoutError,
)
from zerodex.vlm.secrets import redact_secrets

T = TypeVar("T")


@dataclass(frozen=True)
class RetryPolicy:
    """How often and how patiently to retry; see the module docstring for the delay formula."""

    max_retries: int = 4
    base_delay_s: float = 1.0
    max_delay_s: float = 30.0
    jitter: float = 0.5
    seed: int | None = None
    retry_on_timeout: bool = True

    def __post_init__(self) -> None:
        if self.max_retries < 0 or self.base_delay_s < 0 or self.max_delay_s < 0 or not 0 <= self.jitter <= 1:
            raise VLMConfigError(f"RetryPolicy: invalid values {self}")

    def delay_s(self, retry_index: int, rng: random.Random, retry_after_s: float | None = None) -> float:
        """Seconds to wait before retry number `retry_index` (0-based)."""
        nominal = min(self.max_delay_s, self.base_delay_s * (2.0**retry_index))
        delay = nominal * rng.uniform(1.0 - self.jitter, 1.0 + self.jitter)
        if retry_after_s is not None and retry_after_s > delay:
            delay = min(self.max_delay_s, retry_after_s)
        return max(0.0, delay)


@dataclass(frozen=True)
class Failure:
    """A classified failure: the typed error to raise and whether a retry may help."""

    error: VLMBackendError
    retryable: bool
    retry_after_s: float | None = None


class RateLimiter:
    """At most `requests_per_minute` acquisitions in any 60 s window (sliding log)."""

    def __init__(
        self,
        requests_per_minute: float,
        *,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], Awaitable[None]] = asyncio.sleep,
    ) -> None:
        if requests_per_minute <= 0:
            raise VLMConfigError(f"requests_per_minute must be > 0, got {requests_per_minute}")
        self.capacity = max(1, int(requests_per_minute))
        self.window_s = 60.0 * self.capacity / requests_per_minute
        self._clock = clock
        self._sleep = sleep
        self._stamps: collections.deque[float] = collections.deque()
        self._locks: dict[int, asyncio.Lock] = {}  # one per event loop (a Lock binds to its loop)
        self.waited_s = 0.0

    async def acquire(self) -> None:
        loop_id = id(asyncio.get_running_loop())
        lock = self._locks.get(loop_id)
        if lock is None:
            self._locks = {loop_id: asyncio.Lock()}  # forget locks of finished loops
            lock = self._locks[loop_id]
        async with lock:
            while True:
                now = self._clock()
                while self._stamps and now - self._stamps[0] >= self.window_s:
                    self._stamps.popleft()
                if len(self._stamps) < self.capacity:
                    self._stamps.append(now)
                    return
                wait = self.window_s - (now - self._stamps[0])
                self.waited_s += wait
                await self._sleep(wait)


async def call_with_retries(
    make_call: Callable[[], Awaitable[T]],
    *,
    classify: Callable[[BaseException], Failure],
    policy: RetryPolicy,
    timeout_s: float,
    rng: random.Random,
    limiter: RateLimiter | None = None,
    backend: str = "",
    sleep: Callable[[float], Awaitable[None]] = asyncio.sleep,
) -> tuple[T, int]:
    """(result, retries spent) of `make_call()`, retried as the policy says; typed errors only."""
    retries = 0
    while True:
        if limiter is not None:
            await limiter.acquire()
        try:
            result = await asyncio.wait_for(make_call(), timeout=timeout_s)
            return result, retries
        except asyncio.CancelledError:
            raise
        except TimeoutError:
            failure = Failure(
                VLMTimeoutError(f"{backend}: no answer within the {timeout_s:g} s timeout", backend=backend),
                retryable=policy.retry_on_timeout,
            )
        except VLMError as exc:
            if isinstance(exc, VLMBackendError):
                failure = Failure(exc, retryable=False)
            else:
                raise
        except Exception as exc:
            failure = classify(exc)
            if isinstance(failure.error, VLMTimeoutError) and not policy.retry_on_timeout:
                failure = Failure(failure.error, retryable=False)
        if not failure.retryable or retries >= policy.max_retries:
            err = failure.error
            err.retries = retries
            suffix = f" (after {retries} retr{'y' if retries == 1 else 'ies'})" if retries else ""
            err.args = (redact_secrets(str(err)) + suffix,)
            raise err
        await sleep(policy.delay_s(retries, rng, failure.retry_after_s))
        retries += 1
