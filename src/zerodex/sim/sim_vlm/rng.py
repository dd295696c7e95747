"""Per-query random streams of the simulated VLM, derived from (seed, query identity).

A query's answer depends only on the seed and on what is asked (kind, view, label, ...), never on
the order or concurrency of calls, so the same run asked in any order gives the same answers.
"""

from __future__ import annotations

import hashlib

import numpy as np


def query_rng(seed: int, *identity: object) -> np.random.Generator:
    """A Generator seeded from `seed` and the identity parts (strings, ints; joined unambiguously).

    Different identities give statistically independent streams (SeedSequence spawn keys from a
    sha256 of the identity); the same identity always gives the same stream.
    """
    if int(seed) != seed or seed < 0:
        raise ValueError(f"simulated-VLM seed must be a non-negative integer, got {seed!r}")
    text = "\x1f".join(_identity_text(part) for part in identity)
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    words = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4))
    return np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=words))


def _identity_text(part: object) -> str:
    if part is None:
        return "<none>"
    if isinstance(part, (tuple, list)):
        return "(" + ",".join(_identity_text(p) for p in part) + ")"
    return f"{type(part).__name__}:{part}"
