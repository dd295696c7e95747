"""API keys: read from the environment, remembered only to be scrubbed from anything written.

Backends take their key through `api_key_from_env`, which registers it; `redact_secrets`
replaces every registered key (and any key still in the usual environment variables) by "***"
in a text before it reaches a log line, an error message, a cache entry or a run file.

Every key is hidden, whatever its length. A key of `MIN_SUBSTRING_KEY_LEN` (6) characters or
more is replaced wherever it occurs, also inside a longer word. A shorter one (real API keys are
far longer: such values are mostly placeholders for local servers, such as "EMPTY" or "x") is
replaced where it stands as a whole token, not inside a longer run of letters, digits, '_' or '-',
so that "key=x" becomes "key=***" but a key "x" does not turn "max" into "ma***". The price:
any stand-alone occurrence of the same word is hidden too (a key "test" hides the word "test").
"""

from __future__ import annotations

import os
import re
import threading

#: Environment variables that may hold API keys; their values are always scrubbed.
KEY_ENV_VARS: tuple[str, ...] = ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY", "ZERODEX_OPENAI_API_KEY")
#: Keys at least this long are replaced wherever they occur; shorter ones only as whole tokens.
MIN_SUBSTRING_KEY_LEN = 6
#: Characters that continue a token: a short key next to one of these is part of a longer word.
_TOKEN_CHARS = r"A-Za-z0-9_\-"

_registered: set[str] = set()
_lock = threading.Lock()


def register_secret(value: str | None) -> None:
    """Remember `value` (any non-blank string, stripped) so that `redact_secrets` hides it."""
    value = (value or "").strip()
    if value:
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
    """`text` with every known API key replaced by '***' (short keys as whole tokens only)."""
    with _lock:
        secrets = set(_registered)
    for name in KEY_ENV_VARS:
        value = os.environ.get(name, "").strip()
        if value:
            secrets.add(value)
    for secret in sorted(secrets, key=len, reverse=True):
        if len(secret) >= MIN_SUBSTRING_KEY_LEN:
            text = text.replace(secret, "***")
        else:
            text = re.sub(rf"(?<![{_TOKEN_CHARS}]){re.escape(secret)}(?![{_TOKEN_CHARS}])", "***", text)
    return text
