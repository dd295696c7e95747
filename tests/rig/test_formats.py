import json

import numpy as np
import pytest

from zerodex.geometry.camera import Camera, T_world_cam_look_at
from zerodex.geometry.rig import Rig
from zerodex.rig.errors import RigCalibrationError
from zerodex.rig.formats import load_kalibr, load_multical, rig_from_kalibr, rig_to_kalibr, save_kalibr, save_multical

KALIBR_SAMPLE = """cam0:
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.28, 0.07, 0.0002, 1.7e-05]
  distortion_model: radtan
  intrinsics: [461.6, 460.3, 363.0, 248.1]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
cam1:
  T_cn_cnm1:
  - [1.0, 0.0, 0.0, -0.11]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  camera_model: pinhole
  distortion_coeffs: [-0.27, 0.06, 0.0001, 1.0e-05]
  distortion_model: radtan
  intrinsics: [460.0, 459.0, 360.0, 250.0]
  resolution: [752, 480]
  rostopic: /cam1/image_raw
"""


def _rig():
    cams = []
    for i, (eye, dist) in enumerate([((1.0, 0.0, 1.2), [-0.1, 0.02, 0.001, -0.0005]), ((0.2, 0.9, 1.1), []), ((-0.5, -0.6, 1.4), [0.05, -0.01, 0.0, 0.0, 0.0])]):
        K = np.array([[800.0 + 10 * i, 0, 640.5], [0, 805.0, 479.0], [0, 0, 1]])
        cams.append(Camera(f"cam_{i}", K, 1280, 960, T_world_cam_look_at(np.array(eye), np.array([0.0, 0.0, 0.8])), np.array(dist)))
    return Rig(tuple(cams))


def _assert_same(a: Rig, b: Rig, T_align=np.eye(4)):
    assert a.names == b.names
    for ca, cb in zip(a, b):
        assert np.allclose(ca.K, cb.K) and (ca.width, ca.height) == (cb.width, cb.height)
        assert np.allclose(np.pad(ca.dist, (0, 5 - ca.dist.size)), np.pad(cb.dist, (0, 5 - cb.dist.size)))
        assert np.allclose(T_align @ ca.T_world_cam, cb.T_world_cam, atol=1e-9)


def test_kalibr_sample_reads_the_chain():
    rig = rig_from_kalibr(KALIBR_SAMPLE)
    assert rig.names == ("cam0", "cam1")
    # T_cn_cnm1 takes cam0 points to cam1: cam1's centre sits at +0.11 m along cam0's x
    assert np.allclose(rig["cam1"].center_world, [0.11, 0.0, 0.0])
    assert np.allclose(rig["cam0"].K, [[461.6, 0, 363.0], [0, 460.3, 248.1], [0, 0, 1]])
    assert np.allclose(rig["cam1"].dist, [-0.27, 0.06, 0.0001, 1e-5])


def test_kalibr_round_trip_keeps_intrinsics_and_relative_poses(tmp_path):
    rig = _rig()
    path = save_kalibr(rig, tmp_path / "camchain.yaml")
    back = load_kalibr(path, T_world_cam0=rig.cameras[0].T_world_cam)
    _assert_same(rig, back)


def test_multical_round_trip(tmp_path):
    rig = _rig()
    path = save_multical(rig, tmp_path / "calibration.json", master="cam_1")
    doc = json.loads(path.read_text())
    assert set(doc["camera_poses"]) == {"cam_1", "cam_0_to_cam_1", "cam_2_to_cam_1"}
    back = load_multical(path, T_world_master=rig["cam_1"].T_world_cam)
    _assert_same(rig, back)
    # without a world pose the master is the world
    assert np.allclose(load_multical(path)["cam_1"].T_world_cam, np.eye(4))


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace("camera_model: pinhole", "camera_model: omni", 1), "camera_model 'omni'"),
        (lambda t: t.replace("distortion_model: radtan", "distortion_model: equidistant", 1), "equidistant"),
        (lambda t: t.replace("intrinsics: [461.6, 460.3, 363.0, 248.1]", "intrinsics: [461.6, 460.3]"), "'intrinsics' must be a list of 4"),
        (lambda t: t.replace("  - [0.0, 0.0, 0.0, 1.0]\n", "", 1), "4x4"),
        (lambda t: t.replace("cam1:", "cam2:"), "without gaps"),
    ],
)
def test_kalibr_errors_name_the_camera_and_field(edit, message):
    with pytest.raises(RigCalibrationError, match=message):
        rig_from_kalibr(edit(KALIBR_SAMPLE), "camchain.yaml")


def test_multical_errors(tmp_path):
    bad = tmp_path / "calibration.json"
    bad.write_text(json.dumps({"cameras": {"a": {"image_size": [640, 480], "K": [[1, 0], [0, 1]], "dist": [[0, 0, 0, 0, 0]]}}, "camera_poses": {"a": {"R": np.eye(3).tolist(), "T": [0, 0, 0]}}}))
    with pytest.raises(RigCalibrationError, match="camera 'a': field 'K'"):
        load_multical(bad)
    bad.write_text(json.dumps({"cameras": {}, "camera_poses": {}}))
    with pytest.raises(RigCalibrationError, match="exactly one master"):
        load_multical(bad)


def test_export_refuses_what_the_format_cannot_hold():
    cam = _rig().cameras[0]
    wide = Rig((Camera("w", cam.K, cam.width, cam.height, cam.T_world_cam, np.array([0.1, 0.0, 0.0, 0.0, 0.01])),))
    with pytest.raises(RigCalibrationError, match="radtan model holds 4"):
        rig_to_kalibr(wide)
