import json

from typer.testing import CliRunner

from zerodex.cli.app import app
from zerodex.geometry import Rig
from zerodex.geometry.rig_io import rig_to_dict, save_rig
from tests.geometry.helpers import make_camera

runner = CliRunner()


def test_rig_check_prints_a_table_of_cameras(tmp_path):
    path = save_rig(Rig((make_camera("left"), make_camera("top", eye=(0.0, 0.0, 1.5), target=(0.0, 0.1, 0.0)))), tmp_path / "rig.json")
    result = runner.invoke(app, ["rig", "check", str(path)])
    assert result.exit_code == 0, result.output
    assert "left" in result.output and "top" in result.output and "valid" in result.output


def test_rig_check_json_prints_one_object(tmp_path):
    path = save_rig(Rig((make_camera("left"),)), tmp_path / "rig.json")
    result = runner.invoke(app, ["rig", "check", "--json", str(path)])
    doc = json.loads(result.stdout)
    assert doc["valid"] is True and doc["cameras"][0]["name"] == "left"


def test_rig_check_reports_the_error_in_one_line_and_exits_2(tmp_path):
    doc = rig_to_dict(Rig((make_camera("left"),)))
    doc["cameras"][0]["K"][0][0] = -1.0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    from zerodex.cli.app import main
    import sys

    argv = sys.argv
    sys.argv = ["zerodex", "rig", "check", str(path)]
    try:
        main()
    except SystemExit as exc:
        assert exc.code == 2
    else:
        raise AssertionError("expected exit code 2")
    finally:
        sys.argv = argv


def test_help_lists_the_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "rig" in result.output and "bench" in result.output
