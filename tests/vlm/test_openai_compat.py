"""The OpenAI-compatible backend with the real openai client against a loopback stub server."""

from __future__ import annotations

import asyncio
import base64
import io
import json

import pytest
from PIL import Image

from tests.vlm.helpers import (
    FAKE_OPENAI_KEY,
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
    VLMTimeoutError,
)
from zerodex.vlm.openai_compat import OpenAICompatBackend
from zerodex.vlm.queries import GraspAffordanceQuery, ViewPointsQuery
from zerodex.vlm.reliability import RetryPolicy
from zerodex.vlm.schema import answer_schema
from zerodex.vlm.stub_server import StubReply, StubRequest, StubServer


def _backend(server, model="Qwen/Qwen3-VL-8B-Instruct", **kw) -> OpenAICompatBackend:
    kw.setdefault("retry", FAST_RETRY)
    kw.setdefault("timeout_s", 10.0)
    return OpenAICompatBackend(model=model, base_url=server.url + "/v1", api_key=FAKE_OPENAI_KEY, **kw)


def _reply(backend, query):
    async def go():
        try:
            return await backend.ask_reply(query)
        finally:
            await backend.aclose()

    return asyncio.run(go())


def _sent_size(req: StubRequest, index: int = 1) -> tuple[int, int]:
    url = req.body["messages"][0]["content"][index]["image_url"]["url"]
    assert url.startswith("data:image/png;base64,")
    with Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))) as img:
        return img.size


def test_request_shape_model_inline_images_and_schema(stub):
    server = stub([StubReply(text=points_json([200, 100]), tokens_in=40, tokens_out=6)])
    reply = _reply(_backend(server, model="gpt-4o", adapter="yx1000"), view_points_query(w=64, h=48))
    assert reply.answer.points[0].point == [200.0, 100.0] and (reply.tokens_in, reply.tokens_out) == (40, 6)
    (req,) = server.requests
    assert req.path == "/v1/chat/completions"
    assert req.headers["authorization"] == f"Bearer {FAKE_OPENAI_KEY}"
    body = req.body
    assert body["model"] == "gpt-4o" and body["temperature"] == 0.0
    content = body["messages"][0]["content"]
    assert content[0] == {"type": "text", "text": 'Image 1 of 1: camera "left"'}
    assert _sent_size(req) == (64, 48)
    assert "step0_grasp" in content[2]["text"]
    fmt = body["response_format"]
    assert fmt["type"] == "json_schema" and fmt["json_schema"]["strict"] is True
    assert fmt["json_schema"]["schema"] == answer_schema(ViewPointsQuery.answer_type, strict=True)


def test_server_without_json_schema_support_falls_back_to_plain(stub):
    def responder(req: StubRequest) -> StubReply:
        if "response_format" in req.body:
            return StubReply(status=400, text="response_format json_schema is not supported")
        return StubReply(text="```json\n" + points_json() + "\n```")

    server = StubServer(responder).start()
    try:
        backend = _backend(server)
        backend.ask_many_sync([view_points_query(seed=0), view_points_query(seed=1)], concurrency=1)
        assert backend.active_format == "none"
        assert ["response_format" in r.body for r in server.requests] == [True, False, False]
    finally:
        server.stop()


def test_json_object_and_none_formats(stub):
    server = stub([StubReply(text=points_json())])
    _backend(server, response_format="json_object").ask_sync(view_points_query())
    _backend(server, response_format="none").ask_sync(view_points_query())
    assert server.requests[0].body["response_format"] == {"type": "json_object"}
    assert "response_format" not in server.requests[1].body
    with pytest.raises(VLMConfigError):
        _backend(server, response_format="xml")


# model, adapter, native answer text, expected [y, x] 0..1000; the image is 640x480
ADAPTER_CASES = [
    ("Qwen/Qwen2.5-VL-7B-Instruct", None, [321.5, 118.5], [(118.5 + 0.5) / 476 * 1000, (321.5 + 0.5) / 644 * 1000]),
    ("Qwen/Qwen3-VL-8B-Instruct", None, [750, 250], [250.0, 750.0]),
    ("allenai/Molmo-7B-D-0924", None, [75.0, 25.0], [250.0, 750.0]),
    ("my-finetune", "qwen3-vl", [100, 900], [900.0, 100.0]),
    ("gpt-4o", None, [250, 750], [250.0, 750.0]),
]


@pytest.mark.parametrize("model,adapter,native,expected", ADAPTER_CASES)
def test_coordinate_adapters_end_to_end(stub, model, adapter, native, expected):
    server = stub([StubReply(text=points_json(native))])
    answer = _backend(server, model=model, adapter=adapter).ask_sync(view_points_query(w=640, h=480))
    assert answer.points[0].point == pytest.approx(expected)
    if model.startswith("Qwen/Qwen2.5"):
        assert _sent_size(server.requests[0]) == (644, 476)  # multiples of 28: what the model's pixels refer to
        assert "644 pixels wide" in server.requests[0].body["messages"][0]["content"][2]["text"]


def test_grasp_box_through_molmo_adapter(stub):
    server = stub([StubReply(text=json.dumps({"description": "handle", "point": [50, 50], "box_2d": [40, 30, 60, 70]}))])
    q = GraspAffordanceQuery(instruction="x", images=(image(),), object_description="mug", part_description="handle")
    answer = _backend(server, model="allenai/Molmo-7B-D-0924").ask_sync(q)
    assert answer.point == [500.0, 500.0] and answer.box_2d == [300.0, 400.0, 700.0, 600.0]


def test_429_then_success_and_5xx_exhausted(stub):
    server = stub([StubReply(status=429, text="slow"), StubReply(text=points_json())])
    assert _reply(_backend(server), view_points_query()).retries == 1
    server = stub([StubReply(status=502, text="bad gateway")])
    with pytest.raises(VLMBackendError) as info:
        _backend(server).ask_sync(view_points_query())
    assert info.value.status == 502 and info.value.retries == 3 and len(server.requests) == 4


def test_timeout(stub):
    server = stub([StubReply(text=points_json(), delay_s=1.0)])
    with pytest.raises(VLMTimeoutError):
        _backend(server, timeout_s=0.15, retry=RetryPolicy(max_retries=0)).ask_sync(view_points_query())


def test_reask_sends_previous_answer_and_correction(stub):
    server = stub([StubReply(text='{"points": [{"name": "step0_grasp", "point": [5000, 1]}]}'), StubReply(text=points_json())])
    reply = _reply(_backend(server, model="gpt-4o"), view_points_query())
    assert reply.reasks == 1
    messages = server.requests[1].body["messages"]
    assert [m["role"] for m in messages] == ["user", "assistant", "user"]
    assert "5000" in messages[1]["content"] and "less than or equal to 1000" in messages[2]["content"]


def test_reask_disabled_fails_at_once(stub):
    server = stub([StubReply(text="nope")])
    with pytest.raises(VLMAnswerError, match="re-ask disabled"):
        _backend(server, reask=False).ask_sync(view_points_query())
    assert len(server.requests) == 1


def test_cache_replay_only_and_no_key_in_files(stub, tmp_path):
    server = stub([StubReply(text=points_json())])
    log = CallLog(tmp_path / "run" / "vlm_calls.jsonl")
    _backend(server, cache=ResponseCache(tmp_path / "cache"), call_log=log).ask_sync(view_points_query())
    replay = ResponseCache(tmp_path / "cache", "replay-only")
    assert _reply(_backend(server, cache=replay), view_points_query()).cache_hit
    with pytest.raises(VLMCacheMiss):
        _backend(server, cache=replay).ask_sync(view_points_query(seed=3))
    assert len(server.requests) == 1
    for path in tmp_path.rglob("*"):
        if path.is_file():
            assert FAKE_OPENAI_KEY not in path.read_text()


def test_connection_refused_is_a_transport_error_after_retries():
    import socket

    from zerodex.vlm.errors import VLMTransportError

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    backend = OpenAICompatBackend(model="m", base_url=f"http://127.0.0.1:{port}/v1", api_key=FAKE_OPENAI_KEY, retry=FAST_RETRY)
    with pytest.raises(VLMTransportError) as info:
        backend.ask_sync(view_points_query())
    assert info.value.retries == 3


def test_backend_serves_successive_event_loops(stub):
    server = stub([StubReply(text=points_json())])
    backend = _backend(server, model="gpt-4o")
    for _ in range(3):
        assert backend.ask_sync(view_points_query()).points[0].point == [100.0, 200.0]
    assert len(server.requests) == 3
