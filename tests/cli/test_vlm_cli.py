"""`zerodex vlm ping` and `zerodex vlm calls`, driven through the root app."""

from __future__ import annotations

import json
import sys

import pytest
from typer.testing import CliRunner

from tests.vlm.helpers import FAKE_GEMINI_KEY
from zerodex.cli.app import app, main
from zerodex.cli.vlm import PING_DISC_YX_1000, ping_query
from zerodex.vlm.calllog import CallLog, CallRecord
from zerodex.vlm.stub_server import StubReply

runner = CliRunner()


def _disc_answer(dy: float = 0.0) -> str:
    return json.dumps({"points": [{"name": "disc_centre", "point": [PING_DISC_YX_1000[0] + dy, PING_DISC_YX_1000[1]]}]})


def test_ping_query_draws_the_disc_where_it_says():
    img = ping_query().images[0].pixels
    h, w = img.shape[:2]
    red = (img[..., 0] > 200) & (img[..., 1] < 60)
    rows, cols = red.nonzero()
    assert abs((rows.mean() + 0.5) / h * 1000 - PING_DISC_YX_1000[0]) < 5
    assert abs((cols.mean() + 0.5) / w * 1000 - PING_DISC_YX_1000[1]) < 5


def test_ping_openai_json_reports_answer_and_error(stub):
    server = stub([StubReply(text=_disc_answer(10.0), tokens_in=30, tokens_out=4)])
    result = runner.invoke(app, ["vlm", "ping", "--backend", "openai", "--model", "qwen3-vl-test", "--adapter", "yx1000",
                                 "--base-url", server.url + "/v1", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["ok"] is True and doc["backend"] == "openai" and doc["error_1000"] == 10.0 and doc["tokens_in"] == 30


def test_ping_gemini_table(stub, monkeypatch):
    monkeypatch.setenv("GEMINI_API_KEY", FAKE_GEMINI_KEY)
    server = stub([StubReply(text=_disc_answer())])
    result = runner.invoke(app, ["vlm", "ping", "--backend", "gemini", "--base-url", server.url])
    assert result.exit_code == 0, result.output
    assert "gemini-robotics-er-2-preview" in result.output and "ok: gemini" in result.output
    assert FAKE_GEMINI_KEY not in result.output


def test_ping_failure_exits_2_with_json(stub):
    server = stub([StubReply(status=500, text="down")])
    result = runner.invoke(app, ["vlm", "ping", "--backend", "openai", "--model", "m", "--base-url", server.url + "/v1",
                                 "--retries", "0", "--json"])
    assert result.exit_code == 2
    doc = json.loads(result.stdout)  # the one error object every command prints under --json
    assert list(doc) == ["error"] and doc["error"]["type"].endswith("Error") and "HTTP 500" in doc["error"]["message"]
    assert "HTTP 500" in result.stderr and result.stderr.startswith("error:")


def test_ping_failure_without_json_shows_the_table_and_one_red_line(stub):
    server = stub([StubReply(status=500, text="down")])
    result = runner.invoke(app, ["vlm", "ping", "--backend", "openai", "--model", "m", "--base-url", server.url + "/v1", "--retries", "0"])
    assert result.exit_code == 2
    assert "latency_s" in result.stdout
    (line,) = [line for line in result.stderr.splitlines() if line.strip()]
    assert line.startswith("error:") and "HTTP 500" in line
    assert line.count("openai m:") == 1, line  # the backend is named once, not by both backend and command


@pytest.mark.parametrize("value", ["nan", "inf", "0", "-1"])
def test_ping_refuses_a_timeout_that_is_not_a_positive_number_of_seconds(value):
    result = runner.invoke(app, ["vlm", "ping", "--backend", "openai", "--model", "m", "--timeout-s", value, "--json"])
    assert result.exit_code == 2, result.output
    assert "--timeout-s" in json.loads(result.stdout)["error"]["message"] and "--timeout-s" in result.stderr


@pytest.mark.parametrize(
    "args,message",
    [
        (["--backend", "sim"], "simulated capture"),
        (["--backend", "gemini"], "GEMINI_API_KEY"),
        (["--backend", "openai"], "--model"),
        (["--backend", "claude"], "must be one of"),
    ],
)
def test_ping_configuration_errors_are_one_line_exit_2(args, message, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["zerodex", "vlm", "ping", *args])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_calls_summarizes_a_log(tmp_path):
    path = tmp_path / "vlm_calls.jsonl"
    log = CallLog(path)
    log.append(CallRecord(backend="gemini", model="m", kind="view_points", views=["a"], latency_s=0.2, cache_hit=True))
    log.append(CallRecord(backend="gemini", model="m", kind="ray_vote", views=["b"], latency_s=0.4, ok=False, error="x"))
    result = runner.invoke(app, ["vlm", "calls", str(path), "--json"])
    doc = json.loads(result.stdout)
    assert doc["rows"][-1]["calls"] == 2 and doc["rows"][-1]["failed"] == 1
    result = runner.invoke(app, ["vlm", "calls", str(path)])
    assert "2 call(s), 1 failed, 1 cache hit(s)" in result.output


def test_the_vlm_cli_module_imports_on_its_own():
    import subprocess

    # a fresh interpreter, so that no earlier import of zerodex.cli hides an import cycle
    done = subprocess.run([sys.executable, "-c", "import zerodex.cli.vlm"], check=False, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-500:]


def test_calls_json_reports_non_finite_numbers_in_the_log_as_null(tmp_path):
    path = tmp_path / "vlm_calls.jsonl"
    lines = [CallRecord(backend="gemini", model="m", kind="view_points", views=["a"], latency_s=0.2).model_dump(mode="json"),
             CallRecord(backend="gemini", model="m", kind="view_points", views=["a"], latency_s=0.3).model_dump(mode="json")]
    path.write_text("\n".join(json.dumps(r) for r in lines).replace("0.2", "NaN").replace("0.3", "Infinity") + "\n")
    result = runner.invoke(app, ["vlm", "calls", str(path), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout, parse_constant=lambda c: pytest.fail(f"{c} in the JSON output"))
    assert doc["rows"][-1]["calls"] == 2 and doc["run_complete"] is None


def test_calls_reads_the_log_of_an_unfinished_run_with_a_note(tmp_path):
    from zerodex.run_folder import RunFolder

    with pytest.raises(KeyboardInterrupt):
        with RunFolder.open(tmp_path / "run", "ground"):
            CallLog(tmp_path / "run" / "vlm_calls.jsonl").append(
                CallRecord(backend="gemini", model="m", kind="view_points", views=["a"], latency_s=0.2))
            raise KeyboardInterrupt
    result = runner.invoke(app, ["vlm", "calls", str(tmp_path / "run" / "vlm_calls.jsonl"), "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["run_complete"] is False and "did not finish" in result.stderr
