"""Fixtures of the VLM tests: loopback stub servers, and no real API key in the environment."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from tests.vlm.helpers import Script
from zerodex.vlm.stub_server import StubReply, StubServer


@pytest.fixture
def stub() -> Iterator[Callable[[list[StubReply]], StubServer]]:
    """stub([replies]) -> a started StubServer playing them back; stopped after the test."""
    servers: list[StubServer] = []

    def start(replies: list[StubReply]) -> StubServer:
        server = StubServer(Script(replies)).start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.stop()


@pytest.fixture(autouse=True)
def _no_real_keys(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tests never see a real key from the environment."""
    for name in ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY"):
        monkeypatch.delenv(name, raising=False)
