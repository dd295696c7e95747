"""A content-addressed, on-disk cache of VLM responses: what makes runs repeatable and offline.

The key is the sha256 of a canonical JSON document holding the backend family, the model, the
generation settings (`backend.settings()`: temperature, thinking budget, resize policy,
coordinate adapter, ...), the prompt template's tag (kind@version), the rendered prompt text,
and the sha256 of each image's content, in order. Change any of them and the key changes.
An entry (`<root>/<key[:2]>/<key>.json`, written atomically) keeps the model's raw answer text
and token counts; the answer is parsed again when read, so parser fixes apply to old entries.
Nothing secret enters a key or an entry: settings hold no keys, and texts are scrubbed.

Modes: "off" (never read or write), "read-write" (read, and store new valid answers),
"replay-only" (read; a miss raises `VLMCacheMiss` instead of calling the model).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from zerodex.atomic import write_text_atomic
from zerodex.vlm.errors import VLMCacheError, VLMCacheMiss, VLMConfigError
from zerodex.vlm.secrets import redact_secrets

CacheMode = Literal["off", "read-write", "replay-only"]
CACHE_MODES: tuple[str, ...] = ("off", "read-write", "replay-only")
ENTRY_FORMAT = 1


@dataclass(frozen=True)
class CachedResponse:
    """What a cache entry gives back."""

    key: str
    raw_text: str
    tokens_in: int | None
    tokens_out: int | None


def cache_key(
    *,
    backend: str,
    model: str,
    settings: dict[str, Any],
    template_tag: str,
    prompt_text: str,
    image_sha256: Sequence[str],
) -> str:
    """Hex sha256 of the canonical description of one call (see the module docstring)."""
    doc = {
        "backend": backend,
        "model": model,
        "settings": settings,
        "template": template_tag,
        "prompt": prompt_text,
        "images": list(image_sha256),
    }
    try:
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise VLMCacheError(f"cache key: settings are not JSON-serializable: {exc}") from None
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class ResponseCache:
    """Cache entries under `root`, used in `mode` ("off", "read-write" or "replay-only")."""

    def __init__(self, root: str | Path, mode: str = "read-write") -> None:
        mode = mode.replace("_", "-")
        if mode not in CACHE_MODES:
            raise VLMConfigError(f"cache mode must be one of {list(CACHE_MODES)}, got {mode!r}")
        self.root = Path(root)
        self.mode: CacheMode = mode  # type: ignore[assignment]
        self.hits = 0
        self.misses = 0

    def path_for(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.json"

    def get(self, key: str) -> CachedResponse | None:
        """The entry for `key`; None on a miss (read-write), `VLMCacheMiss` on a miss (replay-only)."""
        if self.mode == "off":
            return None
        path = self.path_for(key)
        if not path.exists():
            self.misses += 1
            if self.mode == "replay-only":
                raise VLMCacheMiss(f"replay-only VLM cache {self.root}: no entry {key[:16]}... for this call", key=key)
            return None
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            if doc.get("format") != ENTRY_FORMAT or doc.get("key") != key or not isinstance(doc.get("raw_text"), str):
                raise ValueError("wrong format, key or raw_text")
        except (OSError, ValueError) as exc:
            raise VLMCacheError(f"{path}: unreadable cache entry: {exc}") from None
        self.hits += 1
        return CachedResponse(key=key, raw_text=doc["raw_text"], tokens_in=doc.get("tokens_in"), tokens_out=doc.get("tokens_out"))

    def put(self, key: str, *, raw_text: str, tokens_in: int | None, tokens_out: int | None, meta: dict[str, Any]) -> Path | None:
        """Store a valid answer's raw text (read-write mode only); returns the entry's path."""
        if self.mode != "read-write":
            return None
        doc = {
            "format": ENTRY_FORMAT,
            "key": key,
            "created_unix": time.time(),
            **{k: v for k, v in meta.items() if k not in ("format", "key", "raw_text")},
            "raw_text": raw_text,
            "tokens_in": tokens_in,
            "tokens_out": tokens_out,
        }
        try:
            text = json.dumps(_redacted_values(doc), indent=2, allow_nan=False)
            return write_text_atomic(self.path_for(key), text + "\n")
        except (OSError, TypeError, ValueError) as exc:
            raise VLMCacheError(f"{self.path_for(key)}: cannot write cache entry: {exc}") from None


def _redacted_values(obj: Any) -> Any:
    """`obj` with API keys scrubbed from every string value; field names are ours and stay as they
    are, so a key that happens to equal one ('model', 'key') cannot break the entry's JSON."""
    if isinstance(obj, dict):
        return {k: _redacted_values(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_redacted_values(v) for v in obj]
    if isinstance(obj, str):
        return redact_secrets(obj)
    return obj
