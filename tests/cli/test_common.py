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
