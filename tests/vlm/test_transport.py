"""Classification of HTTP statuses and transport failures into typed, possibly retryable errors."""

from __future__ import annotations

import pytest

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


def _closed_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _remote(kind: str, base_url: str, **kw):
    from tests.vlm.helpers import FAKE_GEMINI_KEY, FAKE_OPENAI_KEY
    from zerodex.vlm.reliability import RetryPolicy

    kw.setdefault("retry", RetryPolicy(max_retries=0))
    if kind == "gemini":
        from zerodex.vlm.gemini import GeminiBackend

        return GeminiBackend(api_key=FAKE_GEMINI_KEY, base_url=base_url, **kw)
    from zerodex.vlm.openai_compat import OpenAICompatBackend

    return OpenAICompatBackend(model="m", base_url=base_url, api_key=FAKE_OPENAI_KEY, **kw)


@pytest.mark.parametrize("kind", ["openai", "gemini"])
def test_a_connection_error_names_the_base_url(kind):
    from tests.vlm.helpers import view_points_query
    from zerodex.vlm.errors import VLMTransportError

    url = f"http://127.0.0.1:{_closed_port()}/v1"
    with pytest.raises(VLMTransportError, match=f"base URL {url}"):
        _remote(kind, url).ask_sync(view_points_query())


@pytest.mark.parametrize("kind", ["openai", "gemini"])
def test_the_base_url_in_an_error_carries_no_key(kind):
    from tests.vlm.helpers import FAKE_GEMINI_KEY, FAKE_OPENAI_KEY, view_points_query
    from zerodex.vlm.errors import VLMTransportError

    port = _closed_port()
    url = f"http://user:hunter2-password@127.0.0.1:{port}/v1"
    with pytest.raises(VLMTransportError) as info:
        _remote(kind, url).ask_sync(view_points_query())
    text = str(info.value)
    assert f"base URL http://127.0.0.1:{port}/v1" in text
    assert "hunter2" not in text and FAKE_OPENAI_KEY not in text and FAKE_GEMINI_KEY not in text


def test_a_timeout_names_the_base_url(stub):
    from tests.vlm.helpers import points_json, view_points_query
    from zerodex.vlm.errors import VLMTimeoutError
    from zerodex.vlm.stub_server import StubReply

    server = stub([StubReply(text=points_json(), delay_s=1.0)])
    with pytest.raises(VLMTimeoutError, match=f"base URL {server.url}/v1"):
        _remote("openai", server.url + "/v1", timeout_s=0.15).ask_sync(view_points_query())


def test_an_http_error_status_names_the_base_url(stub):
    from tests.vlm.helpers import view_points_query
    from zerodex.vlm.errors import VLMBackendError
    from zerodex.vlm.stub_server import StubReply

    server = stub([StubReply(status=404, text="no such route")])
    with pytest.raises(VLMBackendError, match=rf"HTTP 404.*base URL {server.url}/v1"):
        _remote("openai", server.url + "/v1").ask_sync(view_points_query())
