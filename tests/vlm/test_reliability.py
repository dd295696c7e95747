"""Retries with seeded backoff and jitter, the per-call timeout, and the requests-per-minute cap."""

from __future__ import annotations

import asyncio
import random

import pytest

from zerodex.vlm.errors import (
    VLMBackendError,
    VLMConfigError,
    VLMRateLimitError,
    VLMTimeoutError,
)
from zerodex.vlm.reliability import Failure, RateLimiter, RetryPolicy, call_with_retries


def test_backoff_is_exponential_capped_jittered_and_seeded():
    policy = RetryPolicy(base_delay_s=1.0, max_delay_s=8.0, jitter=0.25, seed=3)
    a = [policy.delay_s(k, random.Random(3)) for k in range(6)]
    b = [policy.delay_s(k, random.Random(3)) for k in range(6)]
    assert a == b
    for k, d in enumerate(a):
        nominal = min(8.0, 2.0**k)
        assert 0.75 * nominal <= d <= 1.25 * nominal
    assert policy.delay_s(0, random.Random(0), retry_after_s=5.0) == 5.0
    assert policy.delay_s(0, random.Random(0), retry_after_s=50.0) == 8.0
    assert RetryPolicy(jitter=0.0, base_delay_s=0.5).delay_s(2, random.Random(0)) == 2.0


def test_bad_policy_is_a_config_error():
    with pytest.raises(VLMConfigError):
        RetryPolicy(max_retries=-1)
    with pytest.raises(VLMConfigError):
        RateLimiter(0)


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    async def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s


def test_rate_limiter_caps_requests_per_sliding_minute():
    clock = FakeClock()
    limiter = RateLimiter(3, clock=clock, sleep=clock.sleep)

    async def go() -> list[float]:
        stamps = []
        for _ in range(7):
            await limiter.acquire()
            stamps.append(clock.now)
            clock.now += 1.0
        return stamps

    stamps = asyncio.run(go())
    assert stamps == [0.0, 1.0, 2.0, 60.0, 61.0, 62.0, 120.0]
    for i in range(len(stamps) - 3):
        assert stamps[i + 3] - stamps[i] >= 60.0


def _failing(kinds: list[str], result: str = "ok"):
    """A make_call that raises per `kinds` ('429', '500', '400', 'conn') then returns `result`."""
    state = {"n": 0}

    async def call() -> str:
        i = state["n"]
        state["n"] += 1
        if i < len(kinds):
            raise RuntimeError(kinds[i])
        return result

    return call, state


def _classify(exc: BaseException) -> Failure:
    code = str(exc)
    if code == "429":
        return Failure(VLMRateLimitError("rate limited", status=429), retryable=True, retry_after_s=0.002)
    if code == "500":
        return Failure(VLMBackendError("server error", status=500), retryable=True)
    return Failure(VLMBackendError(f"bad request {code}", status=400), retryable=False)


def _run(call, policy, timeout_s=5.0):
    slept: list[float] = []

    async def sleep(s: float) -> None:
        slept.append(s)

    result = asyncio.run(
        call_with_retries(call, classify=_classify, policy=policy, timeout_s=timeout_s, rng=random.Random(policy.seed), sleep=sleep)
    )
    return result, slept


POLICY = RetryPolicy(max_retries=3, base_delay_s=0.001, max_delay_s=0.004, jitter=0.5, seed=1)


def test_retries_429_and_5xx_then_succeeds():
    call, state = _failing(["429", "500"])
    (result, retries), slept = _run(call, POLICY)
    assert (result, retries, state["n"]) == ("ok", 2, 3)
    assert len(slept) == 2 and slept[0] >= 0.002  # Retry-After honoured


def test_gives_up_after_max_retries_with_typed_error():
    call, state = _failing(["500"] * 10)
    with pytest.raises(VLMBackendError) as info:
        _run(call, POLICY)
    assert info.value.retries == 3 and state["n"] == 4 and "after 3 retries" in str(info.value)


def test_non_retryable_status_fails_at_once():
    call, state = _failing(["400"])
    with pytest.raises(VLMBackendError, match="bad request") as info:
        _run(call, POLICY)
    assert state["n"] == 1 and info.value.retries == 0


def test_timeout_is_retried_then_typed():
    async def hang() -> str:
        await asyncio.sleep(10)
        return "late"

    with pytest.raises(VLMTimeoutError, match="timeout") as info:
        _run(hang, RetryPolicy(max_retries=1, base_delay_s=0.0, seed=0), timeout_s=0.02)
    assert info.value.retries == 1
    with pytest.raises(VLMTimeoutError) as info:
        _run(hang, RetryPolicy(max_retries=3, retry_on_timeout=False), timeout_s=0.02)
    assert info.value.retries == 0


def test_rate_limiter_survives_successive_event_loops():
    clock = FakeClock()
    limiter = RateLimiter(1, clock=clock, sleep=clock.sleep)
    for _ in range(3):
        asyncio.run(limiter.acquire())
    assert clock.now == 120.0
