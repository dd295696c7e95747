"""The VLM backends the `zerodex` command offers: `vlm/`'s remote families and the simulated VLM.

The command line is where the layers meet, so it is the one place that imports `sim/`'s
simulated VLM to have it registered with `zerodex.vlm` (which never imports `sim/`).
"""

from __future__ import annotations

from typing import Any

from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.factory import make_backend as _make_registered_backend

#: The families the command offers, in the order its help lists them.
BACKENDS: tuple[str, ...] = ("gemini", "openai", "sim")


def make_backend(backend: str, **options: Any) -> VLMBackend:
    """`zerodex.vlm.make_backend` with the simulated VLM registered first when "sim" is asked for."""
    if backend not in BACKENDS:
        raise VLMConfigError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if backend == "sim":
        try:
            import zerodex.sim.sim_vlm  # noqa: F401  (registers the "sim" family)
        except ImportError as exc:
            raise VLMConfigError(f"sim: the simulated VLM (zerodex.sim.sim_vlm) is not available: {exc}") from None
    return _make_registered_backend(backend, **options)
