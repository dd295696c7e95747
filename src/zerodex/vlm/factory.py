"""Build a backend by family name ("gemini", "openai", "sim") with the shared options.

The simulated VLM comes from `zerodex.sim.sim_vlm`, imported only when asked for (`vlm/` does not
depend on `sim/`); it answers from a simulated scene or capture's ground truth (`truth`).
"""

from __future__ import annotations

from typing import Any

from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.reliability import RetryPolicy

BACKENDS: tuple[str, ...] = ("gemini", "openai", "sim")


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
    sim: `truth` (a simulated scene or capture), `profile`, `seed`; no cache (answers are seeded).
    """
    remote = dict(timeout_s=timeout_s, retry=retry, requests_per_minute=requests_per_minute,
                  max_concurrency=max_concurrency, cache=cache, call_log=call_log)
    if backend == "gemini":
        from zerodex.vlm.gemini import DEFAULT_GEMINI_MODEL, GeminiBackend

        return GeminiBackend(model=model or DEFAULT_GEMINI_MODEL, base_url=base_url, **remote)  # type: ignore[arg-type]
    if backend == "openai":
        from zerodex.vlm.openai_compat import OpenAICompatBackend

        if not model:
            raise VLMConfigError("openai: --model is needed (the model name the server serves)")
        return OpenAICompatBackend(model=model, base_url=base_url, adapter=adapter, **remote)  # type: ignore[arg-type]
    if backend == "sim":
        if truth is None:
            raise VLMConfigError(
                "sim: the simulated VLM answers from a simulated capture's ground truth; pass --capture DIR "
                "(a capture written by the simulator)"
            )
        try:
            from zerodex.sim.sim_vlm import SimulatedVLM
        except ImportError as exc:
            raise VLMConfigError(f"sim: the simulated VLM (zerodex.sim.sim_vlm) is not available: {exc}") from None
        return SimulatedVLM(truth, profile=profile, seed=seed, max_concurrency=max_concurrency, call_log=call_log)
    raise VLMConfigError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
