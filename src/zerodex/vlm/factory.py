"""Build a backend by family name ("gemini", "openai", "sim") with the shared options.

The remote families (gemini, openai) are registered here; the simulated VLM ("sim") registers
itself when `zerodex.sim.sim_vlm` is imported (`vlm/` never imports `sim/`: the `zerodex`
command, which offers every backend, imports it). See `registry.py`.
"""

from __future__ import annotations

from typing import Any

from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.registry import BackendOptions, backend_builder, register_backend, registered_backends
from zerodex.vlm.reliability import RetryPolicy

def make_backend(
    backend: str,
    *,
    model: str | None = None,
    base_url: str | None = None,
    adapter: str | None = None,
    timeout_s: float = 60.0,
    retry: RetryPolicy | None = None,
    requests_per_minute: float | None = None,
    max_concurrency: int = 8,
    cache: ResponseCache | None = None,
    call_log: CallLog | None = None,
    truth: Any = None,
    profile: str = "default",
    seed: int = 0,
) -> VLMBackend:
    """A backend by family name; `VLMConfigError` saying what is missing.

    gemini: `model` (default gemini-robotics-er-2-preview), `base_url`; key from the environment.
    openai: `model` (required), `base_url`, `adapter`; key from OPENAI_API_KEY if the server wants one.
    sim (once `zerodex.sim.sim_vlm` is imported): `truth` (a simulated scene or capture),
    `profile`, `seed`; no cache (answers are seeded).
    """
    build = backend_builder(backend)
    options = BackendOptions(
        model=model, base_url=base_url, adapter=adapter, timeout_s=timeout_s, retry=retry,
        requests_per_minute=requests_per_minute, max_concurrency=max_concurrency, cache=cache,
        call_log=call_log, truth=truth, profile=profile, seed=seed,
    )
    return build(options)


def _remote_options(o: BackendOptions) -> dict[str, Any]:
    return dict(timeout_s=o.timeout_s, retry=o.retry, requests_per_minute=o.requests_per_minute,
                max_concurrency=o.max_concurrency, cache=o.cache, call_log=o.call_log)


def _build_gemini(o: BackendOptions) -> VLMBackend:
    from zerodex.vlm.gemini import DEFAULT_GEMINI_MODEL, GeminiBackend

    return GeminiBackend(model=o.model or DEFAULT_GEMINI_MODEL, base_url=o.base_url, **_remote_options(o))


def _build_openai(o: BackendOptions) -> VLMBackend:
    from zerodex.vlm.openai_compat import OpenAICompatBackend

    if not o.model:
        raise VLMConfigError("openai: --model is needed (the model name the server serves)")
    return OpenAICompatBackend(model=o.model, base_url=o.base_url, adapter=o.adapter, **_remote_options(o))


register_backend("gemini", _build_gemini)
register_backend("openai", _build_openai)
