"""Classification of HTTP statuses and transport failures into typed, possibly retryable errors."""

from __future__ import annotations

from zerodex.vlm.errors import VLMRateLimitError
from zerodex.vlm.secrets import register_secret
from zerodex.vlm.transport import classify_status

KEY = "transport-test-key-0123456789abcdef"


def test_a_key_cut_by_the_message_limit_leaves_no_fragment():
    register_secret(KEY)
    message = "x" * (300 - len(KEY) // 2) + KEY + " is not a valid API key"  # the 300-char cut falls mid-key
    failure = classify_status(401, message, "gemini m")
    text = str(failure.error)
    assert KEY[: len(KEY) // 2] not in text and KEY[:8] not in text
    assert not failure.retryable


def test_429_408_and_5xx_are_retryable_other_4xx_are_final():
    assert isinstance(classify_status(429, "quota", "b").error, VLMRateLimitError)
    assert classify_status(429, "quota", "b", {"retry-after": "7"}).retry_after_s == 7.0
    assert classify_status(503, "down", "b").retryable and classify_status(408, "slow", "b").retryable
    assert [classify_status(s, "", "b").retryable for s in (400, 401, 403, 404, 422)] == [False] * 5
