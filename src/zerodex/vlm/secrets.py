"""API keys: read from the environment, remembered only to be scrubbed from anything written.

Backends take their key through `api_key_from_env`, which registers it; `redact_secrets`
replaces every registered key (and any key still in the usual environment variables) by "***"
in a text before it reaches a log line, an error message, a cache entry or a run file.
"""

from __future__ import annotations

import os
import threading

#: Environment variables that may hold API keys; their values are always scrubbed.
KEY_ENV_VARS: tuple[str, ...] = ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY", "ZERODEX_OPENAI_API_KEY")

_registered: set[str] = set()
_lock = threading.Lock()


def register_secret(value: str | None) -> None:
    """Remember `value` (if it is at least 6 characters) so that `redact_secrets` hides it."""
    if value and len(value) >= 6:
        with _lock:
            _registered.add(value)


def api_key_from_env(names: tuple[str, ...]) -> str | None:
    """The first non-empty value among the environment variables `names`, registered as a secret."""
    for name in names:
        value = os.environ.get(name, "").strip()
        if value:
            register_secret(value)
            return value
    return None


def redact_secrets(text: str) -> str:
    """`text` with every known API key replaced by '***'."""
    with _lock:
        secrets = set(_registered)
    for name in KEY_ENV_VARS:
        value = os.environ.get(name, "").strip()
        if len(value) >= 6:
            secrets.add(value)
    for secret in sorted(secrets, key=len, reverse=True):
        text = text.replace(secret, "***")
    return text
