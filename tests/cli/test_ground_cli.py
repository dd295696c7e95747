"""`zerodex demo` and `zerodex ground` end to end on a small simulated scene."""

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from zerodex.cli.app import app

runner = CliRunner()


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    result = runner.invoke(app, ["demo", "--views", "3", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out, result


@pytest.mark.slow
def test_demo_writes_the_run_directory_and_prints_its_path_last(demo_run):
    out, result = demo_run
    for rel in ("grounding.json", "contact_sheet.png", "scene_3d.png", "log.txt", "vlm_calls.jsonl", "capture/rig.json", "capture/objects/objects.json"):
        assert (out / rel).exists(), rel
    assert result.output.strip().splitlines()[-1] == str(out)
    assert "simulated VLM" in result.output and "a seeded noise model of a VLM, not a VLM" in " ".join(result.output.split())
    doc = json.loads((out / "grounding.json").read_text())
    assert doc["vlm"]["simulated"] is True and len(doc["views"]) == 3
    assert len(list((out / "overlays").glob("*.png"))) == 3
    assert all(e["error_m"] is not None and e["error_m"] < 0.05 for e in doc["errors_vs_ground_truth"]), doc["errors_vs_ground_truth"]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 5, 7])
def test_demo_grounds_every_keypoint_within_5_cm_with_3_views(seed, tmp_path):
    # Seeds where the only wide voter ('left') declines the grasp point: a fallback must ground it.
    result = runner.invoke(app, ["demo", "--views", "3", "--seed", str(seed), "--out", str(tmp_path / "run"), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    errors = doc["errors_vs_ground_truth"]
    assert errors and all(e["error_m"] is not None and e["error_m"] < 0.05 for e in errors), errors
    assert all(k["confidence"] > 0 for k in doc["keypoints"])


@pytest.mark.slow
def test_ground_on_a_saved_simulated_capture_with_json(demo_run, tmp_path):
    out, _ = demo_run
    result = runner.invoke(app, ["ground", "--capture", str(out / "capture"), "--vlm", "sim", "--views", "2", "--out", str(tmp_path / "g"), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert len(doc["views"]) == 2
    assert doc["keypoints"] and all(k["method"] in ("triangulation", "ray_voting", "depth", "failed") for k in doc["keypoints"])
    assert (tmp_path / "g" / "grounding.json").exists()


@pytest.mark.slow
def test_sim_vlm_refuses_a_real_capture_in_one_line(demo_run, tmp_path):
    out, _ = demo_run
    real = tmp_path / "real"
    shutil.copytree(out / "capture", real)
    (real / "scene.json").unlink()
    from zerodex.cli.app import main
    import sys

    argv = sys.argv
    sys.argv = ["zerodex", "ground", "--capture", str(real), "--vlm", "sim", "--out", str(tmp_path / "r")]
    try:
        with pytest.raises(SystemExit) as info:
            main()
    finally:
        sys.argv = argv
    assert info.value.code == 2


def test_unknown_view_name_is_a_clear_error(tmp_path):
    from zerodex.cli.ground import _select_views
    from zerodex.capture import Capture
    from zerodex.errors import ZeroDexError
    from zerodex.geometry import Rig
    from tests.geometry.helpers import make_camera

    cams = (make_camera("a"), make_camera("b", eye=(1, 1, 1)), make_camera("c", eye=(1, -1, 1)))
    cap = Capture(rig=Rig(cams), images={n: np.zeros((480, 640, 3), np.uint8) for n in "abc"})
    assert _select_views(cap, "2").rig.names == ("a", "b")
    assert _select_views(cap, "c,b").rig.names == ("c", "b")
    with pytest.raises(ZeroDexError, match="unknown camera"):
        _select_views(cap, "a,zz")


def _two_camera_capture():
    from zerodex.capture import Capture
    from zerodex.geometry import Rig
    from tests.geometry.helpers import make_camera

    return Capture(rig=Rig((make_camera("a"), make_camera("b", eye=(1, 1, 1)))), images={n: np.zeros((480, 640, 3), np.uint8) for n in "ab"},
                   instruction="throw away the trash")


@pytest.mark.parametrize("views, match", [("a,a", r"--views: camera 'a' is named more than once"), (" , ", r"--views: no camera named in ' , '")])
def test_views_naming_a_camera_twice_or_none_is_an_error_about_the_option(views, match):
    from zerodex.cli.ground import _select_views
    from zerodex.errors import ZeroDexError

    with pytest.raises(ZeroDexError, match=match):
        _select_views(_two_camera_capture(), views)


def _main_exit(args, capsys):
    from zerodex.cli.app import main
    import sys

    argv = sys.argv
    sys.argv = ["zerodex", *args]
    try:
        with pytest.raises(SystemExit) as info:
            main()
    finally:
        sys.argv = argv
    return info.value.code, capsys.readouterr().err


def test_ground_with_out_naming_a_file_exits_2_in_one_line(tmp_path, capsys):
    from zerodex.capture import save_capture

    save_capture(_two_camera_capture(), tmp_path / "cap")
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for out in (blocker, blocker / "run"):
        code, err = _main_exit(["ground", "--capture", str(tmp_path / "cap"), "--vlm", "openai", "--model", "m",
                                "--base-url", "http://127.0.0.1:9/v1", "--out", str(out)], capsys)
        assert code == 2 and "--out" in err and "Traceback" not in err, err


@pytest.mark.parametrize("views", ["1", "7"])
def test_demo_views_outside_2_to_6_exits_2_before_rendering(tmp_path, capsys, views):
    code, err = _main_exit(["demo", "--views", views, "--out", str(tmp_path / "d")], capsys)
    assert code == 2 and "--views" in err and "2 to 6" in err, err
    assert not (tmp_path / "d").exists()


def test_demo_with_out_naming_a_file_exits_2_in_one_line(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    code, err = _main_exit(["demo", "--views", "2", "--out", str(blocker)], capsys)
    assert code == 2 and "--out" in err and "Traceback" not in err, err


def _saved_capture(tmp_path):
    from zerodex.capture import save_capture

    save_capture(_two_camera_capture(), tmp_path / "cap")
    return tmp_path / "cap"


OPENAI = ["--vlm", "openai", "--model", "m", "--base-url", "http://127.0.0.1:9/v1"]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--views", "1"], "--views 1: grounding needs at least 2 views"),
        (["--views", "b"], "--views b: grounding needs at least 2 views"),
        (["--views", ""], "--views: empty"),
        (["--instruction", ""], "--instruction: empty"),
        (["--instruction", "  \t "], "--instruction: empty"),
        (["--out", ""], "--out: an empty path"),
        (["--seed", "-1"], "--seed"),
    ],
)
def test_ground_refuses_nonsense_in_one_line_before_making_a_run_folder(tmp_path, monkeypatch, extra, words):
    monkeypatch.chdir(tmp_path)
    cap = _saved_capture(tmp_path)
    out = [] if "--out" in extra else ["--out", str(tmp_path / "run")]
    result = runner.invoke(app, ["ground", "--capture", str(cap), *OPENAI, *out, *extra, "--json"])
    assert result.exit_code == 2, result.output
    assert words in json.loads(result.stdout)["error"]["message"] and words in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cap"]  # no run folder, nothing in the current one


@pytest.mark.parametrize("inside", ["", "sub", "sub/deeper"])
def test_ground_never_writes_into_its_capture(tmp_path, inside):
    from zerodex.capture import save_png

    cap = _saved_capture(tmp_path)
    save_png(cap / "contact_sheet.png", np.zeros((4, 4, 3), np.uint8))
    before = {p: p.read_bytes() for p in cap.rglob("*") if p.is_file()}
    out = cap / inside if inside else cap
    result = runner.invoke(app, ["ground", "--capture", str(cap), *OPENAI, "--out", str(out)])
    assert result.exit_code == 2 and "an input the command must not write into" in result.stderr, result.output
    assert {p: p.read_bytes() for p in cap.rglob("*") if p.is_file()} == before


def test_ground_refuses_a_non_empty_out_it_did_not_write(tmp_path):
    cap = _saved_capture(tmp_path)
    out = tmp_path / "mine"
    (out / "overlays").mkdir(parents=True)
    (out / "overlays" / "a.png").write_bytes(b"mine")
    (out / "scene_3d.png").write_bytes(b"mine")
    result = runner.invoke(app, ["ground", "--capture", str(cap), *OPENAI, "--out", str(out)])
    assert result.exit_code == 2 and "zerodex did not write" in result.stderr
    assert (out / "overlays" / "a.png").read_bytes() == b"mine" and (out / "scene_3d.png").read_bytes() == b"mine"


def test_a_failed_ground_removes_the_run_folder_it_created(tmp_path):
    cap = _saved_capture(tmp_path)
    out = tmp_path / "runs" / "g"
    result = runner.invoke(app, ["ground", "--capture", str(cap), "--vlm", "openai", "--out", str(out)])  # no --model
    assert result.exit_code == 2 and "--model" in result.stderr
    assert not (tmp_path / "runs").exists()


def test_demo_refuses_a_negative_seed_in_one_line(tmp_path):
    result = runner.invoke(app, ["demo", "--seed", "-1", "--out", str(tmp_path / "d")])
    assert result.exit_code == 2 and "--seed" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "d").exists()


def test_demo_checks_a_toml_profile_before_rendering(tmp_path, monkeypatch):
    import zerodex.sim.scene

    def no_rendering(*a, **k):
        raise AssertionError("rendered before checking the profile")

    monkeypatch.setattr(zerodex.sim.scene, "make_scene", no_rendering)
    bad = tmp_path / "bad.toml"
    bad.write_text("this is = = not toml")
    result = runner.invoke(app, ["demo", "--views", "2", "--profile", str(bad), "--out", str(tmp_path / "d"), "--json"])
    assert result.exit_code == 2, result.output
    assert json.loads(result.stdout)["error"]["type"] == "ProfileError" and "bad.toml" in result.stderr
    assert not (tmp_path / "d").exists()
