"""Call log: JSONL per run, read back, summary rows and table, keys scrubbed."""

from __future__ import annotations

import pytest
from rich.console import Console

from zerodex.vlm.calllog import CallLog, CallRecord, summarize_calls, summary_table
from zerodex.vlm.errors import VLMError
from zerodex.vlm.secrets import register_secret


def _rec(**kw) -> CallRecord:
    base = dict(backend="gemini", model="m", kind="view_points", views=["left"], latency_s=0.5, tokens_in=10, tokens_out=5)
    return CallRecord(**{**base, **kw})


def test_log_writes_jsonl_after_every_call_and_reads_back(tmp_path):
    path = tmp_path / "run" / "vlm_calls.jsonl"
    log = CallLog(path)
    log.append(_rec())
    assert len(path.read_text().splitlines()) == 1
    log.append(_rec(kind="ray_vote", retries=2, cache_hit=True))
    back = CallLog.read(path)
    assert [r.kind for r in back] == ["view_points", "ray_vote"] and back[1].retries == 2


def test_summary_rows_group_by_backend_model_kind():
    rows = summarize_calls([_rec(), _rec(latency_s=1.5, retries=1), _rec(kind="ray_vote", ok=False, error="x", tokens_in=None, tokens_out=None)])
    by_kind = {r["kind"]: r for r in rows}
    vp = by_kind["view_points"]
    assert (vp["calls"], vp["retries"], vp["mean_latency_s"], vp["max_latency_s"], vp["tokens_in"]) == (2, 1, 1.0, 1.5, 20)
    assert by_kind["ray_vote"]["failed"] == 1 and by_kind["ray_vote"]["tokens_in"] is None
    assert rows[-1]["backend"] == "all" and rows[-1]["calls"] == 3
    console = Console(record=True, width=200)
    console.print(summary_table([_rec()]))
    assert "view_points" in console.export_text()


def test_errors_are_scrubbed_of_registered_keys(tmp_path):
    register_secret("sk-registered-secret-42")
    log = CallLog(tmp_path / "c.jsonl")
    log.append(_rec(ok=False, error="HTTP 401: bad key sk-registered-secret-42"))
    assert "sk-registered-secret-42" not in (tmp_path / "c.jsonl").read_text()
    assert "***" in log.records[0].error


def test_unreadable_log_line_is_a_typed_error(tmp_path):
    (tmp_path / "c.jsonl").write_text('{"backend": 1}\n')
    with pytest.raises(VLMError, match="c.jsonl:1"):
        CallLog.read(tmp_path / "c.jsonl")


@pytest.mark.parametrize("what", ["missing", "folder", "not utf-8"])
def test_unreadable_log_file_is_a_typed_error_naming_it(tmp_path, what):
    path = tmp_path / "vlm_calls.jsonl"
    if what == "folder":
        path.mkdir()
    elif what == "not utf-8":
        path.write_bytes(b"\xff\xfe{}\n")
    with pytest.raises(VLMError, match="vlm_calls.jsonl"):
        CallLog.read(path)
