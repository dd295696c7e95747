"""Errors of the VLM layer: bad queries, unusable answers, failing backends, cache misses.

Every failure this layer reports on purpose is a `VLMError` (a `ZeroDexError`), so callers can
catch one type; nothing here lets an SDK, HTTP or JSON exception escape untyped.

    VLMError
    +-- VLMConfigError        a backend cannot be configured (missing key, unknown model or adapter)
    +-- VLMQueryError         a query is malformed (image of the wrong shape, unknown view, ...)
    +-- VLMAnswerError        the model's answer is not the asked schema, even after one re-ask
    +-- VLMBackendError       the server refused or failed (HTTP status kept), after the retries
    |   +-- VLMRateLimitError     still rate-limited (429) after the retries
    |   +-- VLMTransportError     connection failure, no answer at all
    |       +-- VLMTimeoutError   the per-call timeout elapsed
    +-- VLMCacheError         a cache entry cannot be read or written
        +-- VLMCacheMiss      replay-only cache and no entry for this call
"""

from __future__ import annotations

from zerodex.errors import ZeroDexError


class VLMError(ZeroDexError):
    """Base of every error of the VLM layer."""


class VLMConfigError(VLMError):
    """A backend cannot be set up: missing API key, unknown backend, model or coordinate adapter."""


class VLMQueryError(VLMError):
    """A query is malformed; the message names the query kind, the field and the offending value."""


class VLMAnswerError(VLMError):
    """The model's answer could not be turned into the asked answer type.

    `raw_text` is the model's last raw output (after the re-ask, if one was made), `problems` the
    list of what was wrong with it, `kind` the query kind. The message never contains an API key.
    """

    def __init__(self, message: str, *, raw_text: str | None, kind: str = "", problems: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.raw_text = raw_text
        self.kind = kind
        self.problems = tuple(problems)


class VLMBackendError(VLMError):
    """The backend failed to answer: an HTTP error status, or a retryable failure after all retries.

    `status` is the HTTP status code when there was one, `retries` how many retries were spent.
    """

    def __init__(self, message: str, *, status: int | None = None, retries: int = 0, backend: str = "") -> None:
        super().__init__(message)
        self.status = status
        self.retries = retries
        self.backend = backend


class VLMRateLimitError(VLMBackendError):
    """Still rate-limited (HTTP 429) after the retries."""


class VLMTransportError(VLMBackendError):
    """No answer came back at all: connection refused or reset, DNS, TLS."""


class VLMTimeoutError(VLMTransportError):
    """The per-call timeout elapsed before the answer came back."""


class VLMCacheError(VLMError):
    """A response-cache entry cannot be read (corrupt, wrong version) or written."""


class VLMCacheMiss(VLMCacheError):
    """The cache is replay-only and holds no entry for this call; `key` is the entry's address."""

    def __init__(self, message: str, *, key: str) -> None:
        super().__init__(message)
        self.key = key
