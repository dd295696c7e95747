"""The per-run VLM call log (JSONL, one `CallRecord` per call) and its summary table.

A `CallLog` keeps its records in memory and, when given a path (usually
runs/<name>/vlm_calls.jsonl), rewrites that file atomically after every call, so a crashed run
still leaves a readable log. Error texts are scrubbed of API keys before they are stored.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from zerodex.atomic import write_text_atomic
from zerodex.vlm.secrets import redact_secrets


class CallRecord(BaseModel):
    """One VLM call: what was asked, of whom, how long it took and what it cost."""

    model_config = ConfigDict(frozen=True)
    time_unix: float = Field(default_factory=time.time)
    backend: str
    model: str
    kind: str
    views: list[str]
    latency_s: float
    tokens_in: int | None = None
    tokens_out: int | None = None
    retries: int = 0
    reasks: int = 0
    cache_hit: bool = False
    ok: bool = True
    error: str | None = None


class CallLog:
    """Records of a run's VLM calls; written as JSONL to `path` (if given) after every call."""

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else None
        self._records: list[CallRecord] = []
        self._lock = threading.Lock()

    def append(self, record: CallRecord) -> None:
        if record.error is not None:
            record = record.model_copy(update={"error": redact_secrets(record.error)})
        with self._lock:
            self._records.append(record)
            if self.path is not None:
                write_text_atomic(self.path, "".join(r.model_dump_json() + "\n" for r in self._records))

    @property
    def records(self) -> list[CallRecord]:
        with self._lock:
            return list(self._records)

    def __len__(self) -> int:
        return len(self._records)

    @classmethod
    def read(cls, path: str | Path) -> list[CallRecord]:
        """Read a JSONL call log back (blank lines skipped)."""
        from zerodex.vlm.errors import VLMError

        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise VLMError(f"{path}: cannot read the call log: {getattr(exc, 'strerror', None) or exc}") from None
        records = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                records.append(CallRecord.model_validate(json.loads(line)))
            except Exception as exc:
                raise VLMError(f"{path}:{lineno}: not a call record: {exc}") from None
        return records


def summarize_calls(records: Iterable[CallRecord]) -> list[dict[str, Any]]:
    """One row per (backend, model, kind), plus a final "all" row: calls, failures, cache hits,
    retries, re-asks, mean and max latency (s), tokens in and out (None where unknown)."""
    groups: dict[tuple[str, str, str], list[CallRecord]] = {}
    all_records: list[CallRecord] = []
    for r in records:
        groups.setdefault((r.backend, r.model, r.kind), []).append(r)
        all_records.append(r)
    rows = [_row(b, m, k, rs) for (b, m, k), rs in sorted(groups.items())]
    if all_records:
        rows.append(_row("all", "", "", all_records))
    return rows


def summary_table(records: Iterable[CallRecord], title: str = "VLM calls") -> Any:
    """A rich Table of `summarize_calls(records)`."""
    from rich.table import Table

    rows = summarize_calls(records)
    table = Table(title=title)
    cols = ("backend", "model", "kind", "calls", "failed", "cache hits", "retries", "re-asks", "mean s", "max s", "tokens in", "tokens out")
    for col in cols:
        table.add_column(col, justify="right" if col not in ("backend", "model", "kind") else "left")
    for row in rows:
        table.add_row(
            row["backend"],
            row["model"],
            row["kind"],
            str(row["calls"]),
            str(row["failed"]),
            str(row["cache_hits"]),
            str(row["retries"]),
            str(row["reasks"]),
            f"{row['mean_latency_s']:.3f}",
            f"{row['max_latency_s']:.3f}",
            "-" if row["tokens_in"] is None else str(row["tokens_in"]),
            "-" if row["tokens_out"] is None else str(row["tokens_out"]),
        )
    return table


def _row(backend: str, model: str, kind: str, rs: Sequence[CallRecord]) -> dict[str, Any]:
    lat = [r.latency_s for r in rs]
    tin = [r.tokens_in for r in rs if r.tokens_in is not None]
    tout = [r.tokens_out for r in rs if r.tokens_out is not None]
    return {
        "backend": backend,
        "model": model,
        "kind": kind,
        "calls": len(rs),
        "failed": sum(not r.ok for r in rs),
        "cache_hits": sum(r.cache_hit for r in rs),
        "retries": sum(r.retries for r in rs),
        "reasks": sum(r.reasks for r in rs),
        "mean_latency_s": sum(lat) / len(lat),
        "max_latency_s": max(lat),
        "tokens_in": sum(tin) if tin else None,
        "tokens_out": sum(tout) if tout else None,
    }
