"""A loopback HTTP server that speaks the Gemini and OpenAI chat-completions wire formats.

A test double and a benchmark fixture, not a model: it answers on 127.0.0.1 (random port) with
whatever its `responder` returns for each request, so that the real google-genai and openai
clients can be exercised end to end without a network or an API key.

    POST /v1beta/models/{model}:generateContent   -> Gemini `GenerateContentResponse` JSON
    POST /v1/chat/completions                     -> OpenAI `ChatCompletion` JSON

`responder(request) -> StubReply` decides per request: HTTP status, the model text to wrap (or
a raw body), token counts, and a delay before answering (a fixed latency, or a hang longer
than the client's timeout). Every request is recorded (`requests`) with its path, headers and
parsed JSON body.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass(frozen=True)
class StubRequest:
    """One request the server received."""

    path: str
    headers: dict[str, str]
    body: Any

    @property
    def api(self) -> str:
        """'gemini', 'openai' or 'unknown', from the path."""
        if ":generateContent" in self.path:
            return "gemini"
        if self.path.endswith("/chat/completions"):
            return "openai"
        return "unknown"


@dataclass(frozen=True)
class StubReply:
    """What to answer: `text` wrapped in the API's response JSON, or `raw_body` verbatim."""

    text: str = ""
    status: int = 200
    delay_s: float = 0.0
    tokens_in: int = 11
    tokens_out: int = 7
    raw_body: str | None = None
    headers: dict[str, str] = field(default_factory=dict)


Responder = Callable[[StubRequest], StubReply]


def gemini_body(text: str, tokens_in: int = 11, tokens_out: int = 7) -> dict[str, Any]:
    """A minimal successful generateContent response carrying `text`."""
    return {
        "candidates": [{"content": {"role": "model", "parts": [{"text": text}]}, "finishReason": "STOP", "index": 0}],
        "usageMetadata": {"promptTokenCount": tokens_in, "candidatesTokenCount": tokens_out, "totalTokenCount": tokens_in + tokens_out},
        "modelVersion": "stub",
    }


def openai_body(text: str, model: str, tokens_in: int = 11, tokens_out: int = 7) -> dict[str, Any]:
    """A minimal successful chat.completion response carrying `text`."""
    return {
        "id": "chatcmpl-stub",
        "object": "chat.completion",
        "created": 0,
        "model": model,
        "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": tokens_in, "completion_tokens": tokens_out, "total_tokens": tokens_in + tokens_out},
    }


def error_body(status: int, message: str) -> dict[str, Any]:
    """An error body both SDKs understand (Google's {"error": {code, message, status}} shape)."""
    return {"error": {"code": status, "message": message, "status": "STUB_ERROR", "type": "stub_error"}}


class StubServer:
    """Threaded loopback server; use as a context manager. `url` is http://127.0.0.1:PORT."""

    def __init__(self, responder: Responder) -> None:
        self.responder = responder
        self.requests: list[StubRequest] = []
        self._lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format: str, *args: Any) -> None:  # keep test output quiet
                pass

            def do_POST(self) -> None:  # noqa: N802 (http.server's naming)
                length = int(self.headers.get("content-length") or 0)
                raw = self.rfile.read(length) if length else b""
                try:
                    body = json.loads(raw) if raw else None
                except ValueError:
                    body = raw.decode("utf-8", "replace")
                req = StubRequest(path=self.path, headers={k.lower(): v for k, v in self.headers.items()}, body=body)
                with server._lock:
                    server.requests.append(req)
                try:
                    reply = server.responder(req)
                except Exception as exc:  # a broken responder is a 500, visible to the client
                    reply = StubReply(status=500, raw_body=json.dumps(error_body(500, f"stub responder failed: {exc}")))
                if reply.delay_s > 0:
                    time.sleep(reply.delay_s)
                payload = self._payload(req, reply).encode("utf-8")
                try:
                    self.send_response(reply.status)
                    self.send_header("content-type", "application/json")
                    self.send_header("content-length", str(len(payload)))
                    for k, v in reply.headers.items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(payload)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client gave up (timeout test)

            def _payload(self, req: StubRequest, reply: StubReply) -> str:
                if reply.raw_body is not None:
                    return reply.raw_body
                if reply.status >= 400:
                    return json.dumps(error_body(reply.status, reply.text or "stub error"))
                if req.api == "gemini":
                    return json.dumps(gemini_body(reply.text, reply.tokens_in, reply.tokens_out))
                model = req.body.get("model", "stub") if isinstance(req.body, dict) else "stub"
                return json.dumps(openai_body(reply.text, model, reply.tokens_in, reply.tokens_out))

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return int(self._httpd.server_address[1])

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> "StubServer":
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def __enter__(self) -> "StubServer":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
