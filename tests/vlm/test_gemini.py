"""The Gemini backend with the real google-genai client against a loopback stub server."""

from __future__ import annotations

import base64
import io
import json

import pytest
from PIL import Image

from tests.vlm.helpers import (
    FAKE_GEMINI_KEY,
    FAST_RETRY,
    image,
    points_json,
    view_points_query,
)
from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import (
    VLMAnswerError,
    VLMBackendError,
    VLMCacheMiss,
    VLMConfigError,
    VLMRateLimitError,
    VLMTimeoutError,
)
from zerodex.vlm.gemini import DEFAULT_GEMINI_MODEL, GeminiBackend
from zerodex.vlm.queries import RolesPlanQuery, ViewPointsQuery
from zerodex.vlm.reliability import RetryPolicy
from zerodex.vlm.schema import answer_schema
from zerodex.vlm.stub_server import StubReply


def _backend(server, **kw) -> GeminiBackend:
    kw.setdefault("retry", FAST_RETRY)
    kw.setdefault("timeout_s", 10.0)
    return GeminiBackend(api_key=FAKE_GEMINI_KEY, base_url=server.url, **kw)


def test_request_shape_model_inline_images_and_schema(stub):
    server = stub([StubReply(text=points_json([120, 340]), tokens_in=50, tokens_out=9)])
    backend = _backend(server, temperature=0.3, thinking_budget=128)
    reply = backend.ask_many_sync([view_points_query(w=64, h=48)])[0]
    assert reply.points[0].point == [120.0, 340.0]
    (req,) = server.requests
    assert req.path == f"/v1beta/models/{DEFAULT_GEMINI_MODEL}:generateContent"
    assert req.headers["x-goog-api-key"] == FAKE_GEMINI_KEY
    parts = req.body["contents"][0]["parts"]
    assert parts[0]["text"] == 'Image 1 of 1: camera "left"'
    inline = parts[1].get("inlineData") or parts[1].get("inline_data")
    assert inline.get("mimeType", inline.get("mime_type")) == "image/png"
    with Image.open(io.BytesIO(base64.b64decode(inline["data"].replace("-", "+").replace("_", "/")))) as img:
        assert img.size == (64, 48)
    assert "step0_grasp" in parts[2]["text"]
    config = req.body["generationConfig"]
    assert config["responseMimeType"] == "application/json"
    assert config["responseJsonSchema"] == answer_schema(ViewPointsQuery.answer_type)
    assert config["temperature"] == 0.3
    thinking = config["thinkingConfig"]
    assert thinking.get("thinkingBudget", thinking.get("thinking_budget")) == 128


def test_tokens_and_retries_are_reported(stub):
    server = stub([StubReply(text=points_json(), tokens_in=50, tokens_out=9)])
    reply = _run_reply(_backend(server), view_points_query())
    assert (reply.tokens_in, reply.tokens_out, reply.retries, reply.reasks, reply.cache_hit) == (50, 9, 0, 0, False)


def _run_reply(backend, query):
    import asyncio

    async def go():
        try:
            return await backend.ask_reply(query)
        finally:
            await backend.aclose()

    return asyncio.run(go())


def test_multi_view_query_sends_every_image_in_order(stub):
    answer = {
        "view_descriptions": [{"view": "left", "description": "a"}, {"view": "right", "description": "b"}],
        "need_tool": False, "tool": None, "target": {"name": "cup", "visible_in": ["left"]}, "destination": None,
        "best_view": "left", "best_view_reason": "clear", "recipe": None,
        "plan": [{"label": "GRASP", "moving_ref_kind": "TARGET_BODY_REF", "moving_ref_description": "cup body", "geometric_meaning": "cup handle"}],
    }
    server = stub([StubReply(text=json.dumps(answer))])
    q = RolesPlanQuery(instruction="pick the cup", images=(image("left"), image("right", seed=1)))
    assert _backend(server).ask_sync(q).best_view == "left"
    texts = [p.get("text") for p in server.requests[0].body["contents"][0]["parts"]]
    assert texts[0] == 'Image 1 of 2: camera "left"' and texts[2] == 'Image 2 of 2: camera "right"'


def test_large_images_are_resized_by_the_policy(stub):
    server = stub([StubReply(text=points_json())])
    _backend(server).ask_sync(view_points_query(w=2048, h=1536))
    inline = server.requests[0].body["contents"][0]["parts"][1]
    data = (inline.get("inlineData") or inline.get("inline_data"))["data"]
    with Image.open(io.BytesIO(base64.b64decode(data.replace("-", "+").replace("_", "/")))) as img:
        assert img.size == (1024, 768)


def test_429_then_success_is_retried(stub, tmp_path):
    server = stub([StubReply(status=429, text="slow down"), StubReply(text=points_json())])
    log = CallLog(tmp_path / "calls.jsonl")
    reply = _run_reply(_backend(server, call_log=log), view_points_query())
    assert reply.retries == 1 and len(server.requests) == 2
    assert log.records[0].retries == 1 and log.records[0].ok


def test_5xx_until_retries_are_exhausted(stub):
    server = stub([StubReply(status=503, text="unavailable")])
    with pytest.raises(VLMBackendError) as info:
        _backend(server).ask_sync(view_points_query())
    assert info.value.status == 503 and info.value.retries == 3 and len(server.requests) == 4
    assert not isinstance(info.value, VLMRateLimitError)


def test_persistent_429_is_a_rate_limit_error(stub):
    server = stub([StubReply(status=429, text="quota")])
    with pytest.raises(VLMRateLimitError):
        _backend(server, retry=RetryPolicy(max_retries=1, base_delay_s=0.001, seed=0)).ask_sync(view_points_query())


def test_client_error_is_not_retried(stub):
    server = stub([StubReply(status=400, text="bad schema")])
    with pytest.raises(VLMBackendError, match="400") as info:
        _backend(server).ask_sync(view_points_query())
    assert info.value.retries == 0 and len(server.requests) == 1


def test_timeout(stub):
    server = stub([StubReply(text=points_json(), delay_s=1.0)])
    backend = _backend(server, timeout_s=0.15, retry=RetryPolicy(max_retries=1, base_delay_s=0.001, seed=0))
    with pytest.raises(VLMTimeoutError) as info:
        backend.ask_sync(view_points_query())
    assert info.value.retries == 1 and len(server.requests) == 2


def test_malformed_answer_is_reasked_with_the_problems(stub):
    server = stub([StubReply(text='{"points": [{"name": "wrong", "point": [1, 2]}]}'), StubReply(text=points_json([7, 8]))])
    reply = _run_reply(_backend(server), view_points_query())
    assert reply.reasks == 1 and reply.answer.points[0].point == [7.0, 8.0]
    contents = server.requests[1].body["contents"]
    assert [c["role"] for c in contents] == ["user", "model", "user"]
    assert "wrong" in contents[1]["parts"][0]["text"]
    assert "missing for ['step0_grasp']" in contents[2]["parts"][0]["text"]


def test_still_malformed_after_reask_is_an_answer_error_with_raw_text(stub):
    server = stub([StubReply(text="no idea"), StubReply(text="still no idea")])
    with pytest.raises(VLMAnswerError) as info:
        _backend(server).ask_sync(view_points_query())
    assert info.value.raw_text == "still no idea" and len(server.requests) == 2


def test_cache_hit_miss_and_replay_only_miss(stub, tmp_path):
    server = stub([StubReply(text=points_json([11, 22]))])
    cache = ResponseCache(tmp_path / "cache", "read-write")
    q = view_points_query(seed=0)
    first = _run_reply(_backend(server, cache=cache), q)
    second = _run_reply(_backend(server, cache=cache), q)
    assert (first.cache_hit, second.cache_hit) == (False, True)
    assert second.answer == first.answer and len(server.requests) == 1
    _run_reply(_backend(server, cache=cache, temperature=0.9), q)  # other settings: a miss
    assert len(server.requests) == 2
    replay = ResponseCache(tmp_path / "cache", "replay-only")
    assert _run_reply(_backend(server, cache=replay), q).cache_hit
    with pytest.raises(VLMCacheMiss):
        _backend(server, cache=replay).ask_sync(view_points_query(seed=5))
    assert len(server.requests) == 2


def test_no_key_reaches_any_written_file(stub, tmp_path):
    server = stub([StubReply(text=points_json()), StubReply(status=401, text=f"API key {FAKE_GEMINI_KEY} not valid")])
    cache = ResponseCache(tmp_path / "cache")
    log = CallLog(tmp_path / "run" / "vlm_calls.jsonl")
    backend = _backend(server, cache=cache, call_log=log)
    out = backend.ask_many_sync([view_points_query(seed=0), view_points_query(seed=1)], concurrency=1, return_errors=True)
    assert isinstance(out[1], VLMBackendError) and FAKE_GEMINI_KEY not in str(out[1])
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) == 2
    for path in files:
        assert FAKE_GEMINI_KEY not in path.read_text()


def test_missing_key_is_a_config_error_and_google_key_is_a_fallback(monkeypatch, stub):
    with pytest.raises(VLMConfigError, match="GEMINI_API_KEY"):
        GeminiBackend()
    monkeypatch.setenv("GOOGLE_API_KEY", "google-fallback-key-123")
    server = stub([StubReply(text=points_json())])
    GeminiBackend(base_url=server.url, retry=FAST_RETRY).ask_sync(view_points_query())
    assert server.requests[0].headers["x-goog-api-key"] == "google-fallback-key-123"


def test_connection_refused_is_a_transport_error_after_retries():
    import socket

    from zerodex.vlm.errors import VLMTransportError

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    backend = GeminiBackend(api_key=FAKE_GEMINI_KEY, base_url=f"http://127.0.0.1:{port}", retry=FAST_RETRY)
    with pytest.raises(VLMTransportError) as info:
        backend.ask_sync(view_points_query())
    assert info.value.retries == 3


def test_backend_serves_successive_event_loops(stub):
    server = stub([StubReply(text=points_json())])
    backend = _backend(server)
    for _ in range(3):
        assert backend.ask_sync(view_points_query()).points[0].point == [100.0, 200.0]
    assert len(server.requests) == 3
