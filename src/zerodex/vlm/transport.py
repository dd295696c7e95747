"""Classification of low-level HTTP failures (httpx / httpx2, used by both SDKs) into typed errors."""

from __future__ import annotations

from typing import Any

from zerodex.vlm.errors import (
    VLMBackendError,
    VLMRateLimitError,
    VLMTimeoutError,
    VLMTransportError,
)
from zerodex.vlm.reliability import Failure
from zerodex.vlm.secrets import redact_secrets


def _httpx_modules() -> list[Any]:
    mods = []
    for name in ("httpx2", "httpx"):
        try:
            mods.append(__import__(name))
        except ImportError:
            pass
    return mods


_HTTPX = _httpx_modules()
_TIMEOUT_TYPES = tuple(m.TimeoutException for m in _HTTPX)
_TRANSPORT_TYPES = tuple(m.TransportError for m in _HTTPX) + (ConnectionError, OSError)


def classify_transport(exc: BaseException, backend: str) -> Failure | None:
    """A retryable failure for timeouts and transport errors; None for anything else."""
    if isinstance(exc, _TIMEOUT_TYPES):
        return Failure(VLMTimeoutError(f"{backend}: request timed out ({type(exc).__name__})", backend=backend), retryable=True)
    if isinstance(exc, _TRANSPORT_TYPES):
        return Failure(VLMTransportError(f"{backend}: transport error {type(exc).__name__}: {exc}", backend=backend), retryable=True)
    return None


def classify_status(status: int, message: str, backend: str, headers: Any = None) -> Failure:
    """429, 408 (request timeout) and 5xx are retryable (429 as `VLMRateLimitError`); other statuses are final."""
    retry_after = _retry_after_s(headers)
    # scrub before cutting: a key cut in two by the limit would no longer match and would leak its prefix
    text = f"{backend}: HTTP {status}: {redact_secrets(message)[:300]}"
    if status == 429:
        return Failure(VLMRateLimitError(text, status=status, backend=backend), retryable=True, retry_after_s=retry_after)
    if status >= 500 or status == 408:
        return Failure(VLMBackendError(text, status=status, backend=backend), retryable=True, retry_after_s=retry_after)
    return Failure(VLMBackendError(text, status=status, backend=backend), retryable=False)


def url_for_messages(url: str) -> str:
    """`url` without what may hold a secret: user name and password, query string and fragment
    (`?key=...`), and with any registered key scrubbed from what is left."""
    from urllib.parse import urlsplit, urlunsplit

    try:
        parts = urlsplit(str(url))
        host = parts.hostname or ""
        if ":" in host:  # an IPv6 literal
            host = f"[{host}]"
        netloc = host + (f":{parts.port}" if parts.port is not None else "")
        cleaned = urlunsplit((parts.scheme, netloc, parts.path, "", ""))
    except ValueError:  # not a URL at all (a bad port, say): keep only its scrubbed text
        cleaned = str(url).split("?", 1)[0]
    return redact_secrets(cleaned)


def _retry_after_s(headers: Any) -> float | None:
    if headers is None:
        return None
    try:
        value = headers.get("retry-after")
        return float(value) if value is not None else None
    except (TypeError, ValueError, AttributeError):
        return None
