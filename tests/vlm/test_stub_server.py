"""The loopback stub server: records requests, answers in both wire formats, statuses and raw bodies."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

from zerodex.vlm.stub_server import (
    PointsEchoResponder,
    StubReply,
    StubRequest,
    StubServer,
)


def _post(url: str, body: dict) -> tuple[int, dict]:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), headers={"content-type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=5) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def test_wraps_text_per_api_and_records_requests():
    with StubServer(lambda r: StubReply(text="hello")) as srv:
        status, body = _post(srv.url + "/v1beta/models/m:generateContent", {"contents": []})
        assert status == 200 and body["candidates"][0]["content"]["parts"][0]["text"] == "hello"
        status, body = _post(srv.url + "/v1/chat/completions", {"model": "x"})
        assert body["choices"][0]["message"]["content"] == "hello" and body["model"] == "x"
        assert [r.api for r in srv.requests] == ["gemini", "openai"]


def test_error_status_and_raw_body():
    with StubServer(lambda r: StubReply(status=503, text="overloaded")) as srv:
        status, body = _post(srv.url + "/v1/chat/completions", {})
        assert status == 503 and body["error"]["message"] == "overloaded"
    with StubServer(lambda r: StubReply(raw_body='{"weird": true}')) as srv:
        assert _post(srv.url + "/v1/chat/completions", {}) == (200, {"weird": True})


def test_points_echo_answers_the_listed_targets():
    body = {"messages": [{"content": [{"type": "text", "text": "Points:\n- a (step 0, GRASP): x\n- b (step 1, WAYPOINT): y\n"}]}]}
    reply = PointsEchoResponder(0.0)(StubRequest(path="/v1/chat/completions", headers={}, body=body))
    assert [p["name"] for p in json.loads(reply.text)["points"]] == ["a", "b"]


def test_broken_responder_is_a_500():
    def broken(req):
        raise ValueError("bug")

    with StubServer(broken) as srv:
        status, body = _post(srv.url + "/v1/chat/completions", {})
        assert status == 500 and "bug" in body["error"]["message"]
