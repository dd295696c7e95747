"""Shared CLI helpers: the one-line error and the one-object JSON output."""

import json

import pytest

from zerodex.cli import common


def test_fail_prints_the_message_verbatim_even_with_square_brackets(capsys):
    message = "rig.json: field 'dist' has 3 coefficients (OpenCV k1 k2 p1 p2 [k3 [k4 k5 k6]]); box [y1, x1, y2, x2] [/x]"
    with pytest.raises(SystemExit) as exc:
        common.fail(message)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err.replace("\n", "")


def test_print_json_writes_exactly_one_object_and_rejects_nan(capsys):
    common.print_json({"a": 1})
    assert json.loads(capsys.readouterr().out) == {"a": 1}
    with pytest.raises(ValueError):
        common.print_json({"a": float("nan")})


def _invoke(args):
    from typer.testing import CliRunner

    from zerodex.cli.app import app

    return CliRunner().invoke(app, args)


@pytest.mark.parametrize(
    "args, error_type, words",
    [
        (["rig", "check", "no/such/rig.json", "--json"], "RigError", "no/such/rig.json"),
        (["sim", "render", "--scenario", "throw_away_trash", "--bogus", "--json"], "UsageError", "--bogus"),
        (["sim", "render", "--scenario", "throw_away_trash", "--seed", "-1", "--json"], "UsageError", "--seed"),
        (["sim", "render", "--scenario", "throw_away_trash", "--json"] + ["--seeds", "2"], "UsageError", "--seeds"),
    ],
)
def test_with_json_an_error_prints_one_json_object_and_one_red_line(args, error_type, words):
    result = _invoke(args)
    assert result.exit_code == 2, result.output
    doc = json.loads(result.stdout)
    assert list(doc) == ["error"] and doc["error"]["type"] == error_type and words in doc["error"]["message"]
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and words in lines[0], result.stderr


def test_without_json_a_usage_error_is_one_red_line_naming_the_option_and_nothing_on_stdout():
    result = _invoke(["sim", "render", "--scenario", "throw_away_trash", "--width", "100000"])
    assert result.exit_code == 2
    assert result.stdout == ""
    (line,) = [line for line in result.stderr.splitlines() if line.strip()]
    assert line.startswith("error:") and "--width" in line and "Traceback" not in result.stderr


def test_a_pydantic_report_inside_an_error_is_folded_to_one_line_naming_the_field(tmp_path):
    log = tmp_path / "vlm_calls.jsonl"
    log.write_text('{"backend": "gemini", "model": "m", "kind": "view_points", "views": ["a"], "latency_s": "slow"}\n')
    result = _invoke(["vlm", "calls", str(log)])
    assert result.exit_code == 2
    (line,) = [line for line in result.stderr.splitlines() if line.strip()]
    assert "vlm_calls.jsonl:1" in line and "latency_s" in line and "'slow'" in line


def test_json_safe_turns_non_finite_numbers_into_null():
    doc = common.json_safe({"a": [1.0, float("nan")], "b": {"c": float("inf"), "d": "x"}, "e": (2, -float("inf"))})
    assert doc == {"a": [1.0, None], "b": {"c": None, "d": "x"}, "e": [2, None]}
    common.print_json(doc)  # valid JSON now
