"""`zerodex rig board / calibrate / convert / register` on rendered board images."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from zerodex.cli.app import app
from zerodex.geometry.rig_io import load_rig
from tests.rig.board_scene import TEST_BOARD, default_placements, render_board_images, sim_rig, write_image_folder

runner = CliRunner()


@pytest.fixture(scope="module")
def board_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("boards")
    truth = sim_rig(("front_left", "left", "right"), 1280, 960)
    placements = default_placements(7)
    write_image_folder(out, render_board_images(truth, placements), truth, placements, TEST_BOARD)
    return out, truth


def test_rig_board_writes_a_printable_png(tmp_path, board_folder):
    folder, _ = board_folder
    result = runner.invoke(app, ["rig", "board", "--board", str(folder / "board.toml"), "--out", str(tmp_path / "b.png"), "--dpi", "150", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert abs(doc["width_mm"] - 450.0) < 1.0  # 8 squares of 5 cm and two half-square margins


def test_rig_calibrate_writes_the_rig_and_the_report(tmp_path, board_folder):
    folder, truth = board_folder
    out = tmp_path / "rig.json"
    run = tmp_path / "run"
    result = runner.invoke(app, ["rig", "calibrate", "--images", str(folder), "--board", str(folder / "board.toml"),
                                 "--out", str(out), "--run-dir", str(run), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["rms_px"] < 0.5 and doc["world_frame"] == "world"
    rig = load_rig(out)
    for cam in truth:
        assert np.linalg.norm(rig[cam.name].center_world - cam.center_world) < 0.003
    assert (run / "report.md").is_file() and (run / "detections.png").is_file()
    assert len(list((run / "detections").rglob("*.png"))) == sum(c["images_detected"] for c in doc["cameras"])
    # the table form prints the run folder last
    table = runner.invoke(app, ["rig", "calibrate", "--images", str(folder), "--board", str(folder / "board.toml"),
                                "--out", str(out), "--run-dir", str(run)])
    assert table.exit_code == 0 and table.output.strip().splitlines()[-1] == str(run)
    # and the result converts to Kalibr and multical and back, and `rig check` reads them
    for name in ("camchain.yaml", "calibration.json"):
        conv = runner.invoke(app, ["rig", "convert", str(out), str(tmp_path / name), "--json"])
        assert conv.exit_code == 0, conv.output
        chk = runner.invoke(app, ["rig", "check", str(tmp_path / name), "--json"])
        assert chk.exit_code == 0, chk.output
        assert [c["name"] for c in json.loads(chk.stdout)["cameras"]] == list(rig.names)


def test_rig_calibrate_bad_board_is_one_line_and_exit_2(tmp_path, board_folder):
    folder, _ = board_folder
    bad = tmp_path / "board.toml"
    bad.write_text((folder / "board.toml").read_text().replace("marker_m = 0.0375", "marker_m = 0.06"))
    from zerodex.cli.app import main
    import sys

    argv = sys.argv
    sys.argv = ["zerodex", "rig", "calibrate", "--images", str(folder), "--board", str(bad), "--out", str(tmp_path / "r.json")]
    try:
        with pytest.raises(SystemExit) as exc:
            main()
        assert exc.value.code == 2
    finally:
        sys.argv = argv


@pytest.mark.slow
def test_rig_register_finds_the_robot_base(tmp_path):
    from zerodex.capture import save_png
    from zerodex.geometry.rig_io import save_rig
    from zerodex.rig.board import board_to_toml
    from tests.rig.arm_scene import HAND_BOARD, TRUE_T_WORLD_BASE, arm_poses, render_arm_images, true_T_flange_board

    rig = sim_rig(("front_left", "front_right", "left"), 960, 720)
    T_fb = true_T_flange_board()
    qs = arm_poses(10, 102, TRUE_T_WORLD_BASE, T_fb, rig)
    images = render_arm_images(rig, qs, TRUE_T_WORLD_BASE, T_fb)
    for pose, cams in images.items():
        for cam, img in cams.items():
            save_png(tmp_path / "arm" / cam / f"{pose}.png", img)
    (tmp_path / "joints.json").write_text(json.dumps({f"a{i:02d}": q.tolist() for i, q in enumerate(qs)}))
    (tmp_path / "hand_board.toml").write_text(board_to_toml(HAND_BOARD))
    save_rig(rig, tmp_path / "rig.json")
    result = runner.invoke(app, ["rig", "register", "--rig", str(tmp_path / "rig.json"), "--board", str(tmp_path / "hand_board.toml"),
                                 "--images", str(tmp_path / "arm"), "--joints", str(tmp_path / "joints.json"),
                                 "--out", str(tmp_path / "robot.json"), "--json"])
    assert result.exit_code == 0, result.output
    T = np.array(json.loads((tmp_path / "robot.json").read_text())["T_world_base"])
    assert np.linalg.norm(T[:3, 3] - TRUE_T_WORLD_BASE[:3, 3]) < 0.005
