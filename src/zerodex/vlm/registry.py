"""The registry of VLM backend families: a name ("gemini", "openai", "sim") and a builder.

`vlm/` registers its own remote families (see `factory.py`); a backend that lives elsewhere
registers itself when its module is imported (the simulated VLM in `zerodex.sim.sim_vlm`), so
that `vlm/` never imports the layers that provide backends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.reliability import RetryPolicy


@dataclass(frozen=True)
class BackendOptions:
    """The options `make_backend` passes to every builder; each family uses the ones it knows.

    model, base_url, adapter: a remote model's name, server URL and coordinate adapter.
    timeout_s, retry, requests_per_minute, max_concurrency, cache, call_log: shared reliability.
    truth, profile, seed: what a simulated backend answers from (a simulated scene or capture),
    its noise profile and its seed.
    """

    model: str | None = None
    base_url: str | None = None
    adapter: str | None = None
    timeout_s: float = 60.0
    retry: RetryPolicy | None = None
    requests_per_minute: float | None = None
    max_concurrency: int = 8
    cache: ResponseCache | None = None
    call_log: CallLog | None = None
    truth: Any = None
    profile: str = "default"
    seed: int = 0


#: A builder: the options -> a backend, or `VLMConfigError` naming what is missing.
BackendBuilder = Callable[[BackendOptions], VLMBackend]

_BUILDERS: dict[str, BackendBuilder] = {}


def register_backend(name: str, build: BackendBuilder) -> None:
    """Register (or replace) the family `name`; registering the same builder twice is harmless."""
    if not isinstance(name, str) or not name.strip() or name != name.strip():
        raise ValueError(f"a backend name must be a non-empty word without surrounding blanks, got {name!r}")
    if not callable(build):
        raise TypeError(f"backend {name!r}: the builder must be callable, got {type(build).__name__}")
    _BUILDERS[name] = build


def unregister_backend(name: str) -> None:
    """Forget the family `name` (no error when it was not registered); for tests and plug-ins."""
    _BUILDERS.pop(name, None)


def registered_backends() -> tuple[str, ...]:
    """The registered family names, in registration order."""
    return tuple(_BUILDERS)


def backend_builder(name: str) -> BackendBuilder:
    """The builder of `name`; `VLMConfigError` listing the known families when there is none."""
    try:
        return _BUILDERS[name]
    except KeyError:
        raise VLMConfigError(f"unknown backend {name!r}; known: {', '.join(_BUILDERS)}") from None
