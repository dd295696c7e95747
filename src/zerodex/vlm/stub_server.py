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
import socket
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

            def setup(self) -> None:
                super().setup()
                # headers and body go out in separate writes: without this, Nagle's algorithm and the
                # client's delayed ACK add ~40 ms to every response
                self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

            def do_POST(self) -> None:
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

    def start(self) -> StubServer:
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def __enter__(self) -> StubServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class PointsEchoResponder:
    """A picklable responder for benchmarks: after `delay_s`, answers a points query (Gemini or
    OpenAI format) with every target named in the prompt's target list at [500, 500]."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = float(delay_s)

    def __call__(self, req: StubRequest) -> StubReply:
        prompt = _prompt_text(req)
        names = [line[2:].split(" ", 1)[0] for line in prompt.splitlines() if line.startswith("- ") and "(step " in line]
        return StubReply(text=json.dumps({"points": [{"name": n, "point": [500, 500]} for n in names]}), delay_s=self.delay_s)


def _prompt_text(req: StubRequest) -> str:
    body = req.body if isinstance(req.body, dict) else {}
    if req.api == "gemini":
        parts = body.get("contents", [{}])[0].get("parts", [])
        return "\n".join(p.get("text", "") for p in parts if isinstance(p, dict))
    content = body.get("messages", [{}])[0].get("content", [])
    if isinstance(content, str):
        return content
    return "\n".join(c.get("text", "") for c in content if isinstance(c, dict))


def serve_points_echo_in_subprocess(delay_s: float) -> tuple[str, Callable[[], None]]:
    """Start a `PointsEchoResponder(delay_s)` stub server in a child Python process (so that it
    does not compete for the caller's interpreter lock); returns (url, stop)."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "zerodex.vlm.stub_server", str(float(delay_s))],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stdin is not None
    url = proc.stdout.readline().strip()
    if not url.startswith("http://127.0.0.1:"):
        proc.kill()
        proc.wait(timeout=5)
        raise RuntimeError(f"stub server child did not start (said {url!r})")

    def stop() -> None:
        try:
            proc.stdin.close()  # type: ignore[union-attr]
            proc.wait(timeout=5)
        except Exception:
            proc.kill()
            proc.wait(timeout=5)

    return url, stop


def _main(argv: list[str]) -> None:
    """`python -m zerodex.vlm.stub_server DELAY_S`: serve a points-echo stub until stdin closes."""
    import sys

    server = StubServer(PointsEchoResponder(float(argv[0]) if argv else 0.0)).start()
    sys.stdout.write(server.url + "\n")
    sys.stdout.flush()
    try:
        sys.stdin.read()
    finally:
        server.stop()


if __name__ == "__main__":
    import sys

    _main(sys.argv[1:])
