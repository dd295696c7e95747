"""Calibration on boards the simulator renders at known poses (4 cameras, 8 placements, 1280x960)."""

import numpy as np
import pytest

from zerodex.rig.board import BoardDetection, CharucoTarget, WorldPlacement
from zerodex.rig.calibrate import calibrate_from_detections, calibrate_rig, detect_images, load_calibration_images
from zerodex.rig.errors import RigCalibrationError
from tests.rig.board_scene import TEST_BOARD, default_placements, render_board_images, sim_rig
from tests.rig.calibration_figures import noisy, rig_errors

CAMERAS = ("front_left", "front_right", "left", "right")


@pytest.fixture(scope="module")
def rendered():
    truth = sim_rig(CAMERAS, 1280, 960)
    placements = default_placements(8)
    spec = TEST_BOARD.model_copy(update={"world": WorldPlacement(board_origin_world_m=tuple(placements["world"][:3, 3]))})
    return truth, placements, spec, render_board_images(truth, placements)


@pytest.fixture(scope="module")
def clean_result(rendered):
    truth, placements, spec, images = rendered
    return calibrate_rig(images, spec, world_frame="world")


def test_noise_free_renders_meet_the_goals(rendered, clean_result):
    truth = rendered[0]
    errors = rig_errors(clean_result.rig, truth)
    assert clean_result.rms_px < 0.5
    assert max(e[0] for e in errors.values()) < 2.0, errors  # mm
    assert max(e[1] for e in errors.values()) < 0.2, errors  # degrees
    for cam in truth:
        assert np.allclose(clean_result.rig[cam.name].K, cam.K, atol=3.0)


def test_board_placements_come_out_in_the_world_frame(rendered, clean_result):
    placements = rendered[1]
    assert np.allclose(clean_result.T_world_board["world"], placements["world"], atol=1e-9)
    for frame, T in clean_result.T_world_board.items():
        assert np.linalg.norm(T[:3, 3] - placements[frame][:3, 3]) < 3e-3, frame


def test_reports_cover_every_camera_and_image(rendered, clean_result):
    images = rendered[3]
    assert {c.camera for c in clean_result.cameras} == set(CAMERAS)
    assert len(clean_result.images) == sum(len(f) for f in images.values())
    undetected = [r for r in clean_result.images if r.corners == 0]
    assert all(np.isnan(r.rms_px) for r in undetected)
    for c in clean_result.cameras:
        assert c.images == 8 and 3 <= c.images_detected <= 8 and c.rms_px < 0.5


@pytest.mark.slow
def test_blurred_noisy_renders_with_half_pixel_corner_noise_meet_the_goals(rendered):
    truth, _, spec, _ = rendered
    placements = default_placements(20)  # with noise, 8 placements leave the far cameras ~1 cm off; 20 is a real calibration's count
    images = render_board_images(truth, placements, blur_sigma_px=0.8, noise_sigma=2.0, seed=100)
    target = CharucoTarget.from_spec(spec)
    dets, sizes, frames = detect_images(images, target)
    result = calibrate_from_detections(noisy(dets, 0.5, 100), sizes, frames, target, "world")
    errors = rig_errors(result.rig, truth)
    assert result.rms_px < 0.8
    assert max(e[0] for e in errors.values()) < 5.0, errors


def test_a_camera_that_never_sees_the_board_is_named(rendered):
    truth, placements, spec, images = rendered
    blank = {**images, "blind": {f: np.zeros_like(img) for f, img in images["left"].items()}}
    with pytest.raises(RigCalibrationError, match="camera 'blind': the board was found in none"):
        calibrate_rig(blank, spec)


def test_a_camera_sharing_no_placement_with_the_others_is_named(rendered):
    truth, placements, spec, images = rendered
    target = CharucoTarget.from_spec(spec)
    dets, sizes, frames = detect_images(images, target)
    # the copy of 'left' sees the board only in placements named apart from everyone else's
    for (c, f), d in list(dets.items()):
        if c == "left":
            dets[("island", f + "_alone")] = d
    sizes["island"] = sizes["left"]
    frames["island"] = tuple(f + "_alone" for f in frames["left"])
    with pytest.raises(RigCalibrationError, match="'island' share no board placement"):
        calibrate_from_detections(dets, sizes, frames, target)


def test_image_folder_layouts(tmp_path):
    for cam in ("a", "b"):
        (tmp_path / "per_camera" / cam).mkdir(parents=True)
        for f in ("world", "p1"):
            (tmp_path / "per_camera" / cam / f"{f}.png").write_bytes(b"")
            (tmp_path / "captures" / f / "images").mkdir(parents=True, exist_ok=True)
            (tmp_path / "captures" / f / "images" / f"{cam}.png").write_bytes(b"")
    for layout in ("per_camera", "captures"):
        found = load_calibration_images(tmp_path / layout)
        assert sorted(found) == ["a", "b"] and sorted(found["a"]) == ["p1", "world"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(RigCalibrationError, match="no images found"):
        load_calibration_images(tmp_path / "empty")
    with pytest.raises(RigCalibrationError, match="not a folder"):
        load_calibration_images(tmp_path / "missing")
