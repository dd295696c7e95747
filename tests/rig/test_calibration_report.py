import json

import numpy as np

from zerodex.rig.board import BoardDetection, CharucoTarget, WorldPlacement
from zerodex.rig.calibrate import calibrate_from_detections
from zerodex.rig.calibration_report import detection_picture, write_calibration_report
from tests.rig.board_scene import TEST_BOARD, default_placements, sim_rig


def _projected_result():
    """A calibration from exact projections of the board's corners (no rendering)."""
    truth = sim_rig(("front_left", "left", "right"), 640, 480)
    placements = default_placements(6)
    spec = TEST_BOARD.model_copy(update={"world": WorldPlacement(board_origin_world_m=tuple(placements["world"][:3, 3]))})
    target = CharucoTarget.from_spec(spec)
    dets = {}
    for cam in truth:
        for f, T in placements.items():
            proj = cam.project(target.corners_board_m @ T[:3, :3].T + T[:3, 3])
            ids = np.flatnonzero(proj.in_image)
            dets[(cam.name, f)] = BoardDetection(ids, proj.uv_px[ids] + np.random.default_rng(0).normal(0, 0.2, (len(ids), 2)))
    frames = {c.name: tuple(sorted(placements)) + ("missed",) for c in truth}
    result = calibrate_from_detections(dets, {c.name: (640, 480) for c in truth}, frames, target, "world")
    images = {c.name: {f: np.full((480, 640, 3), 90, np.uint8) for f in frames[c.name]} for c in truth}
    return result, images


def test_report_files_hold_every_camera_and_image(tmp_path):
    result, images = _projected_result()
    written = write_calibration_report(result, images, tmp_path)
    doc = json.loads((tmp_path / "report.json").read_text())
    assert {c["camera"] for c in doc["cameras"]} == {"front_left", "left", "right"}
    missed = [i for i in doc["images"] if i["frame"] == "missed"]
    assert len(missed) == 3 and all(i["corners"] == 0 and i["rms_px"] is None for i in missed)
    md = (tmp_path / "report.md").read_text()
    assert "no board" in md and "front_left" in md
    assert (tmp_path / "detections.png") in written
    assert len(list((tmp_path / "detections").rglob("*.png"))) == len(result.detections)


def test_detection_picture_draws_detections_and_reprojections():
    img = np.zeros((100, 100, 3), np.uint8)
    pic = detection_picture(img, np.array([[50.0, 50.0]]), np.array([[52.0, 50.0]]))
    px = pic.reshape(-1, 3).astype(int)
    assert np.any((px[:, 1] > 150) & (px[:, 0] < 100))  # green circle
    assert np.any((px[:, 0] > 200) & (px[:, 1] < 100))  # red cross
    assert img.sum() == 0  # the input is not drawn on
